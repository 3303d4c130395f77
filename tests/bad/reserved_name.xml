<!-- expect: 3: parameter 't': 't' is a reserved name -->
<bondgraph>
  <parameter name="t" value="1"/>
</bondgraph>
