<!-- expect: 4: algebraic loop -->
<bondgraph>
  <Se id="u1" effort="1"/>
  <one id="j1"/>
  <R id="r1" resistance="1"/>
  <zero id="j0"/>
  <R id="r2" resistance="2"/>
  <R id="r3" resistance="3"/>
  <bond id="b1" from="u1" to="j1"/>
  <bond id="b2" from="j1" to="r1"/>
  <bond id="b3" from="j1" to="j0"/>
  <bond id="b4" from="j0" to="r2"/>
  <bond id="b5" from="j0" to="r3"/>
</bondgraph>
