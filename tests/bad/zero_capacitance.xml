<!-- expect: 5: C 'spring': capacitance 'c' is 0: its law divides by it (parameter 'c' is 0) -->
<bondgraph>
  <parameter name="c" value="2 - 2"/>
  <Se id="u" effort="1"/><zero id="j"/>
  <C id="spring" capacitance="c"/>
  <bond id="b1" from="u" to="j"/><bond id="b2" from="j" to="spring"/>
</bondgraph>
