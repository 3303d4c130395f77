<!-- expect: 3: instance 'board': -->
<bondgraph name="child_error">
  <instance name="board" file="parts/broken.xml"/>
</bondgraph>
