<!-- expect: 6: C 'c2': has no bonds -->
<bondgraph>
  <Se id="u1" effort="1"/>
  <C id="c1" capacitance="1"/>
  <bond id="b1" from="u1" to="c1"/>
  <C id="c2" capacitance="1"/>
</bondgraph>
