<!-- expect: 3: malformed XML: Entity 'foo' not defined -->
<bondgraph>
  <parameter name="k" value="&foo;"/>
</bondgraph>
