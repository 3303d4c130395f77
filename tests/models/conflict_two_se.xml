<?xml version="1.0"?>
<!-- Causal conflict: two effort sources on one 0-junction both impose the junction's single
     effort. tests/test_causality.c expects BG_ERR_CAUSALITY naming 'jeffort', 'bond_ea',
     'bond_eb'. -->
<bondgraph name="conflict_two_se">
  <parameter name="ua" value="1"/>
  <parameter name="ub" value="2"/>
  <Se id="src_a" effort="ua"/>
  <Se id="src_b" effort="ub"/>
  <zero id="jeffort"/>
  <R id="load" resistance="3"/>
  <bond id="bond_ea" from="src_a" to="jeffort"/>
  <bond id="bond_eb" from="src_b" to="jeffort"/>
  <bond id="bond_load" from="jeffort" to="load"/>
</bondgraph>
