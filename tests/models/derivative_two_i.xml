<?xml version="1.0"?>
<!-- Derivative causality: two inertias rigidly joined by a 1-junction (one common flow) and
     pushed by an effort source. Only one of them can set the junction's flow; the other must
     take it, i.e. be in derivative causality. tests/test_causality.c expects a warning with
     exactly one of 'inertia_a', 'inertia_b' flagged, and equations that eliminate it. -->
<bondgraph name="derivative_two_i">
  <parameter name="F" value="1"/>
  <Se id="push" effort="F"/>
  <one id="rigid"/>
  <I id="inertia_a" inertance="1" state="pa"/>
  <I id="inertia_b" inertance="2" state="pb"/>
  <bond id="bond_push" from="push" to="rigid"/>
  <bond id="bond_ia" from="rigid" to="inertia_a"/>
  <bond id="bond_ib" from="rigid" to="inertia_b"/>
</bondgraph>
