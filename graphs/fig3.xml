<?xml version="1.0"?>
<!-- The snakeboard in the second momentum basis: Fig. 3 of Duindam, Blankenstein, Stramigioli,
     "Port-Based Modeling and Analysis of Locomotion" (written out in
     /work/shared/design/snakeboard.md). Reduced energy
     H = alpha1^2/(2 m) + alpha2^2/(2 Jt m) + alpha3^2/(2 Jw), valid for |phi| < pi/2.
     alpha1 is the locked momentum of the board (the nonholonomic momentum, eq. (8)), alpha2 a
     combination of torso and board momentum. Same interface as graphs/fig2.xml: the same
     parameters, inputs, initial pose and initial momenta in the FIRST basis (a1_0 a2_0 a3_0),
     converted here by the note's basis change, so one command line gives one physical state.

     Torso port (effort u1, flow y1 = psi dot): u1 reaches the 1-junction of I(alpha2) through
     an MTF of modulus m r/beta; an MGY of modulus Jt m cos(phi) alpha3/(Jw beta), modulated by
     phi and by the state alpha3, couples that 1-junction to I(alpha1).

     Orientations (docs/format.md: port 1 of a two-port is the bond pointing in; TF e1 = n e2,
     f2 = n f1; GY e1 = r f2, e2 = r f1; at a junction a bond pointing in counts +):
     - The MTF gives the junction the effort (m r/beta) u1 with the modulus as the paper writes
       it only if that effort is its e1 = n e2, so port 1 faces the alpha2 junction:
       alpha2_junction -> mtf -> torso_junction. (Port 1 on the source side would need the
       modulus beta/(m r).)
     - I(alpha2) and the MGY: alpha2_junction -> I_torso, alpha2_junction -> mgy (port 1),
       mgy -> I_board (port 2). The junction's common flow is that of I(alpha2),
       alpha2/(Jt m); the MGY's e2 = r f1 gives d(alpha1)/dt = (Jt m cos(phi) alpha3/(Jw beta))
       alpha2/(Jt m) = cos(phi) alpha2 alpha3/(Jw beta), and its e1 = r f2 = r alpha1/m.
     - All three bonds of alpha2_junction point out of it, so its effort sum reads
       d(alpha2)/dt = -e(b_mtf_in) - e(b_mgy): the MGY term is -Jt cos(phi) alpha1 alpha3/(Jw beta)
       as in the note, and the MTF term -e1 = -(m r/beta) e2 is +(m r/beta) u1 only if the MTF's
       port-2 effort e2 is -u1. The torso port is therefore a two-bond 1-junction,
       torso -> torso_junction <- mtf: its effort sum u1 + e2 = 0 gives e2 = -u1, and its common
       flow is the MTF's f2 = (m r/beta) alpha2/(Jt m) = r alpha2/(beta Jt) = psi dot. The port
       bond b_torso points into the graph as in Fig. 2, so the torso port has the same
       orientation and meaning in both files. (Fig. 3 draws no junction there: it is the one
       sign inversion our orientation rules need to keep both moduli exactly as printed.)
     - Wheel port (effort u2, flow y2 = phi dot): drives I(alpha3) as in Fig. 2.

     x, y, theta, psi, phi are integrals (the reconstruction equations), with
     w = alpha1 - (sin(phi)/beta) alpha2: psi and phi integrate the two port flows. -->
<bondgraph name="snakeboard_fig3">
  <!-- body -->
  <parameter name="m" value="4" unit="kg"/>
  <parameter name="r" value="0.5" unit="m"/>
  <parameter name="Jt" value="0.2" unit="kg m^2"/>
  <parameter name="Jw" value="0.05" unit="kg m^2"/>

  <!-- inputs: torso torque u1 and wheel torque u2 (the defaults of graphs/fig2.xml: phi stays
       in [0, 0.36] over 20 s from rest) -->
  <parameter name="A1" value="0.2" unit="N m"/>
  <parameter name="w1" value="1" unit="rad/s"/>
  <parameter name="ph1" value="pi/2" unit="rad"/>
  <parameter name="A2" value="0.02" unit="N m"/>
  <parameter name="w2" value="1.5" unit="rad/s"/>
  <parameter name="ph2" value="pi/2" unit="rad"/>

  <!-- initial pose, and initial momenta in the first basis (as in graphs/fig2.xml, where
       alpha1 has the unit kg^0.5 m/s: its energy is alpha1^2/2) -->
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

  <!-- storage first, in the order alpha1 alpha2 alpha3 (the state order of the CSV). The
       initial momenta are the note's basis change at phi0, beta0 = sqrt(m r^2 - Jt sin^2 phi0):
         alpha1 = (beta0 a1_0 + sin(phi0) a2_0)/r
         alpha2 = (-Jt sin(phi0) a1_0 + beta0 a2_0)/r
         alpha3 = a3_0 -->
  <I id="I_board" energy="alpha1^2/(2*m)" state="alpha1"
     init="(sqrt(m*r^2 - Jt*sin(phi0)^2)*a1_0 + sin(phi0)*a2_0)/r" label="I :: α1²/(2m)"/>
  <I id="I_torso" energy="alpha2^2/(2*Jt*m)" state="alpha2"
     init="(-Jt*sin(phi0)*a1_0 + sqrt(m*r^2 - Jt*sin(phi0)^2)*a2_0)/r" label="I :: α2²/(2Jt m)"/>
  <I id="I_wheels" energy="alpha3^2/(2*Jw)" state="alpha3" init="a3_0" label="I :: α3²/(2Jw)"/>

  <!-- torso port -->
  <Se id="torso" effort="u1" label="u1"/>
  <one id="torso_junction" label="1"/>
  <MTF id="mtf" modulus="m*r/beta" label="MTF : m r/β"/>
  <one id="alpha2_junction" label="1"/>
  <MGY id="mgy" modulus="Jt*m*cos(phi)*alpha3/(Jw*beta)" label="MGY : Jₜ m cos(φ) α3/(J_w β)"/>

  <bond id="b_torso" from="torso" to="torso_junction"/>
  <bond id="b_mtf" from="mtf" to="torso_junction"/>
  <bond id="b_mtf_in" from="alpha2_junction" to="mtf"/>
  <bond id="b_alpha2" from="alpha2_junction" to="I_torso"/>
  <bond id="b_mgy" from="alpha2_junction" to="mgy"/>
  <bond id="b_alpha1" from="mgy" to="I_board"/>

  <!-- wheel port -->
  <Se id="wheels" effort="u2" label="u2"/>
  <bond id="b_wheel" from="wheels" to="I_wheels"/>

  <!-- reconstruction equations, w = alpha1 - (sin(phi)/beta) alpha2 -->
  <integral name="x" rate="cos(phi)*cos(theta)*(alpha1 - sin(phi)/beta*alpha2)/m" init="x0"/>
  <integral name="y" rate="cos(phi)*sin(theta)*(alpha1 - sin(phi)/beta*alpha2)/m" init="y0"/>
  <integral name="theta" rate="sin(phi)*(alpha1 - sin(phi)/beta*alpha2)/(m*r)" init="theta0"/>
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
