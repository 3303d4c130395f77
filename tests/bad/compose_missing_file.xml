<!-- expect: 3: instance 'board': cannot open -->
<bondgraph name="missing">
  <instance name="board" file="parts/no_such_board.xml"/>
</bondgraph>
