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
