<!-- expect: 5: connect: instance 'ctl' has no port 'drvie' (ports: out, gain) -->
<bondgraph name="unknown_port">
  <instance name="board" file="parts/board.xml"/>
  <instance name="ctl" file="parts/ctl.xml"/>
  <connect from="ctl.drvie" to="board.drive"/>
</bondgraph>
