<!-- expect: 5: R 'r': resistance '1/R1' is inf (parameter 'R1' is 0) -->
<bondgraph name="divide_by_parameter">
  <parameter name="R1" value="0"/>
  <Se id="u" effort="1"/>
  <R id="r" resistance="1/R1"/>
  <I id="m" inertance="1" state="p"/>
  <one id="j"/>
  <bond id="b1" from="u" to="j"/><bond id="b2" from="j" to="r"/><bond id="b3" from="j" to="m"/>
</bondgraph>
