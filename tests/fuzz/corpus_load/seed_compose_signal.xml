<?xml version="1.0"?>
<!-- The damper's gain is the mass's speed: dp/dt = -c (p/m)^2, so p(t) = 1/(1/p0 + c t/m^2). -->
<bondgraph name="compose_signal">
  <parameter name="c" value="0.8"/>
  <instance name="mass" file="parts/mass.xml"/>
  <instance name="damp" file="parts/damper.xml">
    <set name="c" value="c"/>
  </instance>
  <connect from="mass.drive" to="damp.out"/>
  <connect from="mass.speed" to="damp.gain"/>
  <output name="speed" value="mass.p/mass.m"/>
</bondgraph>
