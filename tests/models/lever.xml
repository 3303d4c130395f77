<?xml version="1.0"?>
<!-- A lever: a constant force F pushes port 1 of a transformer of modulus n (bond b1 points in);
     port 2 (bond b2 points out) moves a mass on a spring. With e1 = n e2 and f2 = n f1 the mass
     feels F/n and moves n times faster than the pushed end: m x'' + k x = F/n.
     Used by tests/test_sim.c and tests/test_causality.c. -->
<bondgraph name="lever">
  <parameter name="F" value="3" unit="N"/>
  <parameter name="n" value="2.5" unit="1"/>
  <parameter name="m" value="0.5" unit="kg"/>
  <parameter name="k" value="2" unit="N/m"/>
  <parameter name="x0" value="-0.2" unit="m"/>
  <parameter name="p0" value="0.1" unit="kg m/s"/>

  <Se id="push" effort="F" label="Se: F"/>
  <TF id="lever" modulus="n" label="TF: n"/>
  <one id="tip" label="1"/>
  <I id="mass" inertance="m" state="p" init="p0" label="I: m"/>
  <C id="spring" capacitance="1/k" state="x" init="x0" label="C: 1/k"/>

  <bond id="b1" from="push" to="lever"/>
  <bond id="b2" from="lever" to="tip"/>
  <bond id="b3" from="tip" to="mass"/>
  <bond id="b4" from="tip" to="spring"/>

  <output name="push_speed" value="flow(b1)"/>
  <output name="tip_force" value="effort(b2)"/>
</bondgraph>
