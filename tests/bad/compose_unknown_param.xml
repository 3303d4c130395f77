<!-- expect: 5: instance 'board': parts/board.xml has no parameter 'mass' -->
<bondgraph name="unknown_param">
  <parameter name="m" value="3"/>
  <instance name="board" file="parts/board.xml">
    <set name="mass" value="m"/>
  </instance>
</bondgraph>
