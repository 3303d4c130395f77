<!-- expect: 5: instance 'board': parameter 'm' is set twice (first at line 4) -->
<bondgraph name="set_twice">
  <instance name="board" file="parts/board.xml">
    <set name="m" value="1"/>
    <set name="m" value="2"/>
  </instance>
</bondgraph>
