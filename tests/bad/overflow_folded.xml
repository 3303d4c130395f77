<!-- expect: 6: the rate of state 'x', with the parameters' values: 1e+200*1e+200 overflows [compile] -->
<bondgraph name="overflow_folded">
  <parameter name="p" value="1e200"/>
  <Se id="u" effort="1"/>
  <R id="r" effort="p*p*f"/>
  <I id="m" inertance="1" state="x"/>
  <one id="j"/>
  <bond id="b1" from="u" to="j"/><bond id="b2" from="j" to="r"/><bond id="b3" from="j" to="m"/>
</bondgraph>
