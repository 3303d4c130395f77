<!-- expect: 4: connect 'a.b': unexpected element <set> inside it -->
<bondgraph name="set_outside">
  <instance name="board" file="a.xml"/>
  <connect from="a.b" to="c.d"><set name="m" value="1"/></connect>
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
