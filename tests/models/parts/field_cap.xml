<?xml version="1.0"?>
<!-- The field of field_loop.xml as a part with two power ports (its stand-ins: flow sources of
     0 when nothing is connected). Used by field_composite.xml. -->
<bondgraph name="field_cap">
  <parameter name="Cap" value="0.5"/>
  <port name="charge" element="open_x"/>
  <port name="gap" element="open_y"/>
  <Sf id="open_x" flow="0"/>
  <Sf id="open_y" flow="0"/>
  <field type="C" id="f" energy="x^2/(2*(Cap + y))">
    <port state="x" init="1"/>
    <port state="y" init="0.2"/>
  </field>
  <bond id="bx" from="open_x" to="f_x"/>
  <bond id="by" from="open_y" to="f_y"/>
</bondgraph>
