<!-- expect: 3: instance 'board': -->
<bondgraph name="child_error">
  <instance name="board" file="a.xml"/>
</bondgraph>

-->8--
<?xml version="1.0"?>
<bondgraph name="broken">
  <I id="mass" inertance="m"/>
</bondgraph>
