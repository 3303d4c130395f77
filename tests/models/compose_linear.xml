<?xml version="1.0"?>
<!-- A mass coasting against a linear damper: p(t) = p0 exp(-c t / m). -->
<bondgraph name="compose_linear">
  <parameter name="m" value="2"/>
  <parameter name="c" value="0.8"/>
  <instance name="mass" file="parts/mass.xml">
    <set name="m" value="m"/>
    <set name="p0" value="1.5"/>
  </instance>
  <instance name="damp" file="parts/damper.xml">
    <set name="c" value="c"/>
  </instance>
  <connect from="damp.out" to="mass.drive"/>
</bondgraph>
