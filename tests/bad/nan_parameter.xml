<!-- expect: 3: parameter 'bad' evaluates to -->
<bondgraph>
  <parameter name="bad" value="0*(1/0)"/>
  <Se id="u" effort="bad"/><one id="j"/><I id="i" inertance="1"/>
  <bond id="b1" from="u" to="j"/><bond id="b2" from="j" to="i"/>
</bondgraph>
