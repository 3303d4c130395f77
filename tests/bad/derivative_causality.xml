<!-- expect: 6: derivative causality -->
<bondgraph>
  <Se id="u1" effort="1"/>
  <one id="j1"/>
  <I id="m1" inertance="1"/>
  <I id="m2" inertance="2"/>
  <bond id="b1" from="u1" to="j1"/>
  <bond id="b2" from="j1" to="m1"/>
  <bond id="b3" from="j1" to="m2"/>
</bondgraph>
