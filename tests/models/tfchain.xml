<?xml version="1.0"?>
<!-- A gear train: a constant torque T drives two transformers in series (moduli n1, n2) onto a
     1-junction that carries a flywheel and a viscous brake. The flywheel's bond is drawn
     pointing OUT of the I element (from="wheel"), against the usual habit, to exercise the sign
     convention: its port flow is minus the bond's flow, so its momentum runs negative when the
     torque is positive: dp/dt = -T/(n1 n2) - (c/J) p.
     Used by tests/test_sim.c and tests/test_causality.c. -->
<bondgraph name="tfchain">
  <parameter name="T" value="2" unit="N m"/>
  <parameter name="n1" value="0.5" unit="1"/>
  <parameter name="n2" value="4" unit="1"/>
  <parameter name="J" value="0.25" unit="kg m^2"/>
  <parameter name="c" value="0.5" unit="N m s"/>
  <parameter name="p0" value="0.3" unit="N m s"/>

  <Se id="drive" effort="T" label="Se: T"/>
  <TF id="gear1" modulus="n1" label="TF: n1"/>
  <TF id="gear2" modulus="n2" label="TF: n2"/>
  <one id="axle" label="1"/>
  <I id="wheel" inertance="J" state="p" init="p0" label="I: J"/>
  <R id="brake" resistance="c" label="R: c"/>

  <bond id="b1" from="drive" to="gear1"/>
  <bond id="b2" from="gear1" to="gear2"/>
  <bond id="b3" from="gear2" to="axle"/>
  <bond id="b4" from="wheel" to="axle"/>
  <bond id="b5" from="axle" to="brake"/>

  <output name="axle_speed" value="flow(b3)"/>
</bondgraph>
