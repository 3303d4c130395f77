<!-- expect: 4: include cycle -->
<bondgraph name="cycle">
  <instance name="board" file="parts/board.xml"/>
  <instance name="again" file="compose_cycle.xml"/>
</bondgraph>
