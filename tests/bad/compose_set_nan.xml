<!-- expect: 4: parameter 'board.m' evaluates to NaN [compile] -->
<bondgraph name="set_nan">
  <instance name="board" file="parts/board.xml">
    <set name="m" value="0/0"/>
  </instance>
</bondgraph>
