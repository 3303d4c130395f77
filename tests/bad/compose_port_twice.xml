<!-- expect: 7: connect: port 'board.drive' is already connected (line 6) -->
<bondgraph name="twice">
  <instance name="board" file="parts/board.xml"/>
  <instance name="ctl" file="parts/ctl.xml"/>
  <instance name="ctl2" file="parts/ctl.xml"/>
  <connect from="ctl.out" to="board.drive"/>
  <connect from="ctl2.out" to="board.drive"/>
</bondgraph>
