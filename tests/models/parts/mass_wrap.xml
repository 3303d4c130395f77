<?xml version="1.0"?>
<!-- A composite that re-exports its instance's power port as its own ("drive") and offers a
     signal port of the instance's names: as parts/mass.xml, one level deeper. -->
<bondgraph name="mass_wrap">
  <port name="drive" element="mass.drive"/>
  <port name="speed" value="mass.p/mass.m"/>
  <instance name="mass" file="mass.xml"/>
</bondgraph>
