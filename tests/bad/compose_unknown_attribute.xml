<!-- expect: 3: instance 'board': unknown attribute 'flie' (allowed: name, file) -->
<bondgraph name="unknown_attribute">
  <instance name="board" file="parts/board.xml" flie="x"/>
</bondgraph>
