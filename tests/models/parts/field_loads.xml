<?xml version="1.0"?>
<!-- The coil and the mass of field_loop.xml as a part with two power ports that give power
     out (their stand-ins: efforts of 0). Used by field_composite.xml. -->
<bondgraph name="field_loads">
  <parameter name="L" value="1"/>
  <parameter name="m" value="2"/>
  <port name="coil_port" element="to_x"/>
  <port name="mass_port" element="to_y"/>
  <Se id="to_x" effort="0"/>
  <Se id="to_y" effort="0"/>
  <one id="j1"/>
  <one id="j2"/>
  <I id="coil" inertance="L" state="p1"/>
  <I id="mass" inertance="m" state="p2"/>
  <bond id="b1" from="j1" to="to_x"/>
  <bond id="b2" from="j1" to="coil"/>
  <bond id="b3" from="j2" to="to_y"/>
  <bond id="b4" from="j2" to="mass"/>
</bondgraph>
