<!-- expect: 4: integral 'z': attribute 'rate': comparisons do not chain: write (a < b) and (b < c) -->
<bondgraph>
  <parameter name="a" value="1"/>
  <integral name="z" rate="if(0 &lt; a &lt; 2, 1, 0)"/>
</bondgraph>
