<!-- expect: 3: '1x' is not a valid name -->
<bondgraph>
  <parameter name="1x" value="1"/>
</bondgraph>
