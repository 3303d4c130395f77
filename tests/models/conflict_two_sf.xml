<?xml version="1.0"?>
<!-- Causal conflict: two flow sources on one 1-junction both impose the junction's single
     flow. tests/test_causality.c expects BG_ERR_CAUSALITY naming 'jflow', 'bond_fa', 'bond_fb'. -->
<bondgraph name="conflict_two_sf">
  <parameter name="va" value="1"/>
  <parameter name="vb" value="2"/>
  <Sf id="src_a" flow="va"/>
  <Sf id="src_b" flow="vb"/>
  <one id="jflow"/>
  <R id="load" resistance="3"/>
  <bond id="bond_fa" from="src_a" to="jflow"/>
  <bond id="bond_fb" from="src_b" to="jflow"/>
  <bond id="bond_load" from="jflow" to="load"/>
</bondgraph>
