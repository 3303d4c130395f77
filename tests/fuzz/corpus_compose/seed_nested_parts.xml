<bondgraph name="nested">
  <instance name="outer" file="a.xml"/>
</bondgraph>
-->8--
<bondgraph name="outer">
  <parameter name="k" value="3"/>
  <port name="drive" element="inner.drive"/>
  <instance name="inner" file="b.xml">
    <set name="m" value="k*2"/>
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
