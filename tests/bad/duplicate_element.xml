<!-- expect: 5: duplicate element id 'j1' (first defined at line 3) -->
<bondgraph>
  <one id="j1"/>
  <Se id="u1" effort="1"/>
  <zero id="j1"/>
  <bond id="b1" from="u1" to="j1"/>
</bondgraph>
