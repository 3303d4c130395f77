<!-- expect: 7: duplicate bond id 'b1' (first defined at line 6) -->
<bondgraph>
  <Se id="u1" effort="1"/>
  <one id="j1"/>
  <R id="r1" resistance="1"/>
  <bond id="b1" from="u1" to="j1"/>
  <bond id="b1" from="j1" to="r1"/>
</bondgraph>
