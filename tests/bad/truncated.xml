<!-- expect: 3: malformed XML: the file ends inside <one> (line 3) -->
<bondgraph name="truncated">
  <one id="j">
