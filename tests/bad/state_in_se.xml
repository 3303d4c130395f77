<!-- expect: 3: Se 'u1': attribute 'effort': state 'x' is not allowed here (use MSe) -->
<bondgraph>
  <Se id="u1" effort="2*x"/>
  <one id="j1"/>
  <C id="c1" capacitance="1" state="x"/>
  <bond id="b1" from="u1" to="j1"/>
  <bond id="b2" from="j1" to="c1"/>
</bondgraph>
