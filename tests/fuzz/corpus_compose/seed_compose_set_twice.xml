<!-- expect: 5: instance 'board': parameter 'm' is set twice (first at line 4) -->
<bondgraph name="set_twice">
  <instance name="board" file="a.xml">
    <set name="m" value="1"/>
    <set name="m" value="2"/>
  </instance>
</bondgraph>

-->8--
<?xml version="1.0"?>
<!-- A part for the composition error files: a mass driven at a power port. -->
<bondgraph name="part_board">
  <parameter name="m" value="2"/>
  <port name="drive" element="source"/>
  <port name="speed" value="p/m"/>
  <Se id="source" effort="0"/>
  <I id="mass" inertance="m" state="p"/>
  <bond id="b1" from="source" to="mass"/>
</bondgraph>
