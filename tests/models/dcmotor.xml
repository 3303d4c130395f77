<?xml version="1.0"?>
<!-- Armature-controlled DC motor: a voltage V drives the armature loop (resistance Ra,
     inductance La); the gyrator K turns current into torque and speed into back-emf; the rotor
     (inertia J, viscous friction b) turns. Steady speed w = K V / (Ra b + K^2).
     Used by tests/test_sim.c and tests/test_causality.c. -->
<bondgraph name="dcmotor">
  <parameter name="V" value="12" unit="V"/>
  <parameter name="Ra" value="1" unit="ohm"/>
  <parameter name="La" value="0.5" unit="H"/>
  <parameter name="K" value="0.01" unit="N m/A"/>
  <parameter name="J" value="0.01" unit="kg m^2"/>
  <parameter name="b" value="0.1" unit="N m s"/>

  <Se id="supply" effort="V" label="Se: V"/>
  <one id="armature" label="1"/>
  <R id="Ra_el" resistance="Ra" label="R: Ra"/>
  <I id="La_el" inertance="La" state="lambda" label="I: La"/>
  <GY id="motor" modulus="K" label="GY: K"/>
  <one id="shaft" label="1"/>
  <I id="rotor" inertance="J" state="h" label="I: J"/>
  <R id="friction" resistance="b" label="R: b"/>

  <bond id="b1" from="supply" to="armature"/>
  <bond id="b2" from="armature" to="Ra_el"/>
  <bond id="b3" from="armature" to="La_el"/>
  <bond id="b4" from="armature" to="motor"/>
  <bond id="b5" from="motor" to="shaft"/>
  <bond id="b6" from="shaft" to="rotor"/>
  <bond id="b7" from="shaft" to="friction"/>

  <output name="current" value="flow(b3)"/>
  <output name="speed" value="flow(b6)"/>
</bondgraph>
