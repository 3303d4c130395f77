<?xml version="1.0"?>
<!-- Mass-spring-damper pushed by a constant force F0 from t = 0 (a step), released from
     x(0) = x0 with momentum p(0) = p0. Underdamped with these numbers:
     wn = sqrt(k/m) = 2, sigma = b/(2m) = 0.1, wd = sqrt(wn^2 - sigma^2).
     Used by tests/test_sim.c (closed form) and tests/test_causality.c (strokes). -->
<bondgraph name="msd">
  <parameter name="m" value="2" unit="kg"/>
  <parameter name="k" value="8" unit="N/m"/>
  <parameter name="b" value="0.4" unit="N s/m"/>
  <parameter name="F0" value="1" unit="N"/>
  <parameter name="x0" value="0.1" unit="m"/>
  <parameter name="p0" value="0.3" unit="kg m/s"/>

  <Se id="force" effort="F0" label="Se: F0"/>
  <one id="v" label="1"/>
  <I id="mass" inertance="m" state="p" init="p0" label="I: m"/>
  <C id="spring" capacitance="1/k" state="x" init="x0" label="C: 1/k"/>
  <R id="damper" resistance="b" label="R: b"/>

  <bond id="b1" from="force" to="v"/>
  <bond id="b2" from="v" to="mass"/>
  <bond id="b3" from="v" to="spring"/>
  <bond id="b4" from="v" to="damper"/>

  <output name="velocity" value="flow(b2)"/>
</bondgraph>
