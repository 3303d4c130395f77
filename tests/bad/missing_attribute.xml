<!-- expect: 5: bond 'b3': missing attribute 'to' -->
<bondgraph>
  <Se id="u1" effort="1"/>
  <R id="r1" resistance="1"/>
  <bond id="b3" from="u1"/>
</bondgraph>
