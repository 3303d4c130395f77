<?xml version="1.0"?>
<!-- A capacitive two-port field H = x^2/(2 (Cap + y)) (a capacitor whose plate gap y moves)
     closed on a coil (port x) and a mass (port y): no source, no R, so H + p1^2/(2L) +
     p2^2/(2m) is conserved. The cross effort on port y is dH/dy = -x^2/(2 (Cap + y)^2).
     Used by tests/test_field.c, also as the flat twin of field_composite.xml. -->
<bondgraph name="field_loop">
  <parameter name="Cap" value="0.5"/>
  <parameter name="L" value="1"/>
  <parameter name="m" value="2"/>
  <field type="C" id="f" energy="x^2/(2*(Cap + y))">
    <port state="x" init="1"/>
    <port state="y" init="0.2"/>
  </field>
  <one id="j1"/>
  <one id="j2"/>
  <I id="coil" inertance="L" state="p1"/>
  <I id="mass" inertance="m" state="p2"/>
  <bond id="b1" from="j1" to="f_x"/>
  <bond id="b2" from="j1" to="coil"/>
  <bond id="b3" from="j2" to="f_y"/>
  <bond id="b4" from="j2" to="mass"/>
  <output name="ey" value="effort(b3)"/>
</bondgraph>
