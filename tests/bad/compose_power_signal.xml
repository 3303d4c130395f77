<!-- expect: 5: connect: 'board.speed' is a signal output and 'ctl.out' is a power port; a power port connects only to a power port -->
<bondgraph name="power_signal">
  <instance name="board" file="parts/board.xml"/>
  <instance name="ctl" file="parts/ctl.xml"/>
  <connect from="board.speed" to="ctl.out"/>
</bondgraph>
