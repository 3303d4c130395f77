<!-- expect: 4: parameter 'w': -->
<bondgraph>
  <parameter name="k" value="8"/>
  <parameter name="w" value="2*(k+"/>
</bondgraph>
