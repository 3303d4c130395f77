<!-- expect: 3: Se 'u1': needs exactly 1 bond, has 2 -->
<bondgraph>
  <Se id="u1" effort="1"/>
  <R id="r1" resistance="1"/>
  <R id="r2" resistance="1"/>
  <bond id="b1" from="u1" to="r1"/>
  <bond id="b2" from="u1" to="r2"/>
</bondgraph>
