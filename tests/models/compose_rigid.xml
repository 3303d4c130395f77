<?xml version="1.0"?>
<!-- Two masses joined rigidly: the second is in derivative causality, and the diagnostic must
     point into parts/mass_out.xml or parts/mass.xml, not into this file. -->
<bondgraph name="compose_rigid">
  <instance name="a" file="parts/mass.xml"/>
  <instance name="b" file="parts/mass_out.xml"/>
  <connect from="b.shaft" to="a.drive"/>
</bondgraph>
