<?xml version="1.0"?>
<!-- Fig. 4 of Duindam, Blankenstein, Stramigioli: the controller (graphs/controller.xml)
     attached to the snakeboard in the first (Fig. 2) momentum basis (fig2.xml). The board's torso and
     wheel ports meet the controller's; the board's wheel angle phi modulates the controller's
     MTF. The inputs of the board are replaced by the controller, so the loop is closed and
     conserves H + kt xt^2/2 + kw phi^2/2 (the H column). Defaults: the note's numbers, from rest
     with phi(0) = 0.3 and xt(0) = 1: the board travels about 7.8 m in 30 s.

     The same command line drives graphs/fig4.xml and graphs/fig4-basis2.xml:
       bond simulate graphs/fig4.xml -t 30 -p m=6 -p kw=2 -->
<bondgraph name="fig4">
  <!-- the board -->
  <parameter name="m" value="4" unit="kg"/>
  <parameter name="r" value="0.5" unit="m"/>
  <parameter name="Jt" value="0.2" unit="kg m^2"/>
  <parameter name="Jw" value="0.05" unit="kg m^2"/>
  <!-- initial pose, and momenta in the first basis (as in the board files) -->
  <parameter name="x0" value="0" unit="m"/>
  <parameter name="y0" value="0" unit="m"/>
  <parameter name="theta0" value="0" unit="rad"/>
  <parameter name="psi0" value="0" unit="rad"/>
  <parameter name="phi0" value="0.3" unit="rad"/>
  <parameter name="a1_0" value="0" unit="kg^0.5 m/s"/>
  <parameter name="a2_0" value="0" unit="kg m^2/s"/>
  <parameter name="a3_0" value="0" unit="kg m^2/s"/>
  <!-- the controller -->
  <parameter name="kw" value="2" unit="N m/rad"/>
  <parameter name="kt" value="1" unit="N/m"/>
  <parameter name="a" value="1" unit="1"/>
  <parameter name="xt0" value="1" unit="m"/>

  <instance name="board" file="a.xml">
    <set name="m" value="m"/>
    <set name="r" value="r"/>
    <set name="Jt" value="Jt"/>
    <set name="Jw" value="Jw"/>
    <set name="x0" value="x0"/>
    <set name="y0" value="y0"/>
    <set name="theta0" value="theta0"/>
    <set name="psi0" value="psi0"/>
    <set name="phi0" value="phi0"/>
    <set name="a1_0" value="a1_0"/>
    <set name="a2_0" value="a2_0"/>
    <set name="a3_0" value="a3_0"/>
  </instance>
  <instance name="controller" file="b.xml">
    <set name="kw" value="kw"/>
    <set name="kt" value="kt"/>
    <set name="a" value="a"/>
    <set name="xt0" value="xt0"/>
    <set name="phi0" value="phi0"/>
  </instance>

  <connect from="controller.torso" to="board.torso"/>
  <connect from="controller.wheel" to="board.wheel"/>
  <connect from="board.phi" to="controller.phi"/>

  <output name="distance" value="sqrt((board.x - x0)^2 + (board.y - y0)^2)"/>
</bondgraph>

-->8--
<?xml version="1.0"?>
<!-- The snakeboard in the first momentum basis: Fig. 2 of Duindam, Blankenstein, Stramigioli,
     "Port-Based Modeling and Analysis of Locomotion" (written out in
     /work/shared/design/snakeboard.md). Reduced energy H = (alpha1^2 + alpha2^2/Jt + alpha3^2/Jw)/2,
     valid for |phi| < pi/2.

     Torso port (effort u1, flow y1 = psi dot): a 0-junction, so the torque u1 acts both on
     I(alpha2), the torso's absolute angular momentum (d(alpha2)/dt = u1), and, through an MTF, on
     I(alpha1), the locked momentum of the board.

     Orientation of the MTF. The convention is e1 = n e2, f2 = n f1, port 1 = the bond pointing
     in. The 0-junction hands the MTF the effort u1, and I(alpha1) in integral causality must
     receive its effort from the MTF. With the bonds I(alpha1) -> MTF -> 0 (port 1 on the I side,
     port 2 on the junction side), the MTF computes e1 = n u1 directly, so d(alpha1)/dt = e1 =
     n u1 and n = -sin(phi)/beta gives the note's d(alpha1)/dt = -(sin(phi)/beta) u1 with no
     division. (The other orientation, 0 -> MTF -> I, would need e2 = e1/n, i.e. a modulus
     -beta/sin(phi), singular at phi = 0.) Flows check out: the bond I -> MTF points out of the
     I, so its flow is -alpha1; the MTF's port-2 flow is n (-alpha1) = (sin(phi)/beta) alpha1, and
     the junction gives the port flow y1 = alpha2/Jt - (sin(phi)/beta) alpha1 = psi dot.

     Wheel port (effort u2, flow y2 = phi dot): drives I(alpha3), the wheels' momentum, with no
     energy coupling to the rest; phi, the integral of this flow, modulates the MTF.

     x, y, theta, psi, phi are integrals (the reconstruction equations): no bond drives them.
     psi and phi integrate the two port flows, which the note defines as psi dot and phi dot. -->
<bondgraph name="snakeboard_fig2">
  <!-- body -->
  <parameter name="m" value="4" unit="kg"/>
  <parameter name="r" value="0.5" unit="m"/>
  <parameter name="Jt" value="0.2" unit="kg m^2"/>
  <parameter name="Jw" value="0.05" unit="kg m^2"/>

  <!-- inputs: torso torque u1 and wheel torque u2. With phase pi/2 the momenta alpha2, alpha3
       oscillate about zero, and phi = (A2/(w2^2 Jw)) (1 - cos(w2 t)) stays in [0, 0.36] -->
  <parameter name="A1" value="0.2" unit="N m"/>
  <parameter name="w1" value="1" unit="rad/s"/>
  <parameter name="ph1" value="pi/2" unit="rad"/>
  <parameter name="A2" value="0.02" unit="N m"/>
  <parameter name="w2" value="1.5" unit="rad/s"/>
  <parameter name="ph2" value="pi/2" unit="rad"/>

  <!-- initial pose and momenta. The units are what the laws make of them (bond check proves
       it): alpha1, with energy alpha1^2/2, is a momentum scaled by 1/sqrt(kg), so kg^0.5 m/s;
       alpha2 and alpha3 are angular momenta, kg m^2/s -->
  <parameter name="x0" value="0" unit="m"/>
  <parameter name="y0" value="0" unit="m"/>
  <parameter name="theta0" value="0" unit="rad"/>
  <parameter name="psi0" value="0" unit="rad"/>
  <parameter name="phi0" value="0" unit="rad"/>
  <parameter name="a1_0" value="0" unit="kg^0.5 m/s"/>
  <parameter name="a2_0" value="0" unit="kg m^2/s"/>
  <parameter name="a3_0" value="0" unit="kg m^2/s"/>

  <signal name="u1" value="A1*sin(w1*t + ph1)"/>
  <signal name="u2" value="A2*sin(w2*t + ph2)"/>
  <signal name="beta" value="sqrt(m*r^2 - Jt*sin(phi)^2)"/>

  <!-- torso port. I(alpha1) is written before I(alpha2) because states are numbered in file
       order of the storage elements, then the integrals: the CSV columns read alpha1 alpha2
       alpha3 x y theta psi phi, as in graphs/fig3.xml. -->
  <Se id="torso" effort="u1" label="u1"/>
  <zero id="torso_junction" label="0"/>
  <I id="I_board" energy="alpha1^2/2" state="alpha1" init="a1_0" label="I :: α1²/2"/>
  <I id="I_torso" energy="alpha2^2/(2*Jt)" state="alpha2" init="a2_0" label="I :: α2²/(2Jt)"/>
  <MTF id="mtf" modulus="-sin(phi)/beta" label="MTF : −sin(φ)/β"/>

  <bond id="b_torso" from="torso" to="torso_junction"/>
  <bond id="b_alpha2" from="torso_junction" to="I_torso"/>
  <bond id="b_alpha1" from="I_board" to="mtf"/>
  <bond id="b_mtf" from="mtf" to="torso_junction"/>

  <!-- wheel port -->
  <Se id="wheels" effort="u2" label="u2"/>
  <I id="I_wheels" energy="alpha3^2/(2*Jw)" state="alpha3" init="a3_0" label="I :: α3²/(2Jw)"/>
  <bond id="b_wheel" from="wheels" to="I_wheels"/>

  <!-- reconstruction equations -->
  <integral name="x" rate="r*cos(theta)*cos(phi)/beta*alpha1" init="x0"/>
  <integral name="y" rate="r*sin(theta)*cos(phi)/beta*alpha1" init="y0"/>
  <integral name="theta" rate="sin(phi)/beta*alpha1" init="theta0"/>
  <integral name="psi" rate="flow(b_torso)" init="psi0"/>
  <integral name="phi" rate="flow(b_wheel)" init="phi0"/>

  <output name="y1" value="flow(b_torso)"/>
  <output name="y2" value="flow(b_wheel)"/>

  <!-- ports, for composition (graphs/fig4.xml): the torso and wheel ports with their effort
       sources as stand-ins (what acts when nothing is connected), and the wheel angle -->
  <port name="torso" element="torso"/>
  <port name="wheel" element="wheels"/>
  <port name="phi" value="phi"/>
</bondgraph>

-->8--
<?xml version="1.0"?>
<!-- The Fig. 4 controller of Duindam, Blankenstein, Stramigioli, "Port-Based Modeling and
     Analysis of Locomotion", Section IV-C (written out in the snakeboard note).

     Wheel port: a C of stiffness kw on a 1-junction with the port. Its state phi_w starts at the
     board's phi0, so phi_w = phi and the port effort is u2 = -kw phi: the wheels oscillate with
     I(alpha3).

     Torso port: a C of stiffness kt, state xt, reached through an MTF of modulus a xt sin(phi),
     where phi is the board's wheel angle, a signal input. The bonds run jt -> MTF -> C with port 1
     of the MTF on the port side, so the MTF multiplies: e1 = n kt xt and, through the 1-junction
     whose two bonds both point out, u1 = -e1 = -a kt xt^2 sin(phi); the C's flow is
     d(xt)/dt = n y1 = a xt sin(phi) psi dot. On the Fig. 2 board this gives
     d(alpha1)/dt = a kt xt^2 sin(phi)^2 / beta >= 0, and the loop conserves
     H + kt xt^2/2 + kw phi^2/2.

     Standalone, both ports are flow sources of zero (a board held at rest) and phi is phi0. -->
<bondgraph name="controller">
  <parameter name="kw" value="2" unit="N m/rad"/>
  <parameter name="kt" value="1" unit="N/m"/>
  <parameter name="a" value="1" unit="1"/>
  <parameter name="xt0" value="1" unit="m"/>
  <parameter name="phi0" value="0.3" unit="rad"/>

  <!-- ports: power at the torso and the wheels, the wheel angle as a signal input -->
  <port name="torso" element="torso"/>
  <port name="wheel" element="wheel"/>
  <port name="phi" default="phi0"/>

  <!-- torso -->
  <Sf id="torso" flow="0" label="y1"/>
  <one id="jt" label="1"/>
  <MTF id="mtf" modulus="a*xt*sin(phi)" label="MTF : a xₜ sin(φ)"/>
  <C id="Ct" energy="kt*xt^2/2" state="xt" init="xt0" label="C :: ½kₜxₜ²"/>
  <bond id="b_torso" from="jt" to="torso"/>
  <bond id="b_jm" from="jt" to="mtf"/>
  <bond id="b_mc" from="mtf" to="Ct"/>

  <!-- wheels -->
  <Sf id="wheel" flow="0" label="y2"/>
  <one id="jw" label="1"/>
  <C id="Cw" energy="kw*phi_w^2/2" state="phi_w" init="phi0" label="C :: ½k_wφ²"/>
  <bond id="b_wheel" from="jw" to="wheel"/>
  <bond id="b_wc" from="jw" to="Cw"/>
</bondgraph>
