<!-- expect: 5: parameter 'board.m' is 0 here, and I 'board.mass' divides by it: inertance 'm' ( -->
<bondgraph name="set_zero">
  <parameter name="none" value="0"/>
  <instance name="board" file="parts/board.xml">
    <set name="m" value="none"/>
  </instance>
</bondgraph>
