<!-- expect: 5: bond 'b3': unknown element 'I9' -->
<bondgraph>
  <Se id="u1" effort="1"/>
  <I id="I1" inertance="1"/>
  <bond id="b3" from="u1" to="I9"/>
</bondgraph>
