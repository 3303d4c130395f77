<!-- expect: 5: R 'r': attribute 'effort': 1e+200*1e+200 overflows (column 6) [load] -->
<bondgraph>
  <Se id="u" effort="1"/>
  <one id="j"/>
  <R id="r" effort="1e200*1e200*f"/>
  <bond id="b1" from="u" to="j"/><bond id="b2" from="j" to="r"/>
</bondgraph>
