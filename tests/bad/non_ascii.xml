<!-- expect: 4: parameter 'x': non-ASCII character 'é' (names are ASCII letters, digits and _) (column 2) [load] -->
<bondgraph>
  <parameter name="R" value="2"/>
  <parameter name="x" value="Ré*2"/>
</bondgraph>
