<?xml version="1.0"?>
<!-- A part: a second mass whose port gives power out (its bond points from the mass to the
     stand-in), so that joining it to parts/mass.xml puts two masses on one bond. -->
<bondgraph name="mass_out">
  <port name="shaft" element="free"/>
  <I id="body2" inertance="1" state="p2"/>
  <Sf id="free" flow="0"/>
  <bond id="b_shaft" from="body2" to="free"/>
</bondgraph>
