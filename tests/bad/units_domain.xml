<!-- expect: 7: C 'cap': the capacitance gives an effort of s A/kg, its bond carries V [load] -->
<bondgraph>
  <parameter name="V" value="5" unit="V"/>
  <parameter name="Cap" value="0.02" unit="kg"/>
  <Se id="source" effort="V"/>
  <zero id="node"/>
  <C id="cap" capacitance="Cap"/>
  <bond id="b1" from="source" to="node"/>
  <bond id="b2" from="node" to="cap"/>
</bondgraph>
