<!-- expect: 4: parameter 'big': 2^1024 overflows (column 6) [load] -->
<bondgraph>
  <parameter name="k" value="2"/>
  <parameter name="big" value="1 + 2^1024*k"/>
  <Se id="u" effort="big"/><one id="j"/><I id="i" inertance="1"/>
  <bond id="b1" from="u" to="j"/><bond id="b2" from="j" to="i"/>
</bondgraph>
