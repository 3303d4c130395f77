<!-- expect: 5: I 'i': inertance 'm - 1' is 0: its law divides by it -->
<bondgraph>
  <parameter name="m" value="1"/>
  <Se id="u" effort="1"/><one id="j"/>
  <I id="i" inertance="m - 1"/>
  <bond id="b1" from="u" to="j"/><bond id="b2" from="j" to="i"/>
</bondgraph>
