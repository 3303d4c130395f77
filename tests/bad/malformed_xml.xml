<!-- expect: 4: malformed XML -->
<bondgraph>
  <one id="j1">
</bondgraph>
