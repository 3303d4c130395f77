<!-- expect: 3: instance 'board': cannot open -->
<bondgraph name="missing">
  <instance name="board" file="missing.xml"/>
</bondgraph>
