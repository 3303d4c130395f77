<!-- expect: 5: connect: instance 'ctl' has no port 'drvie' (ports: out, gain) -->
<bondgraph name="unknown_port">
  <instance name="board" file="a.xml"/>
  <instance name="ctl" file="b.xml"/>
  <connect from="ctl.drvie" to="board.drive"/>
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

-->8--
<?xml version="1.0"?>
<!-- A part for the composition error files: a damper at a power port, gain from a signal. -->
<bondgraph name="part_ctl">
  <parameter name="c" value="0.5"/>
  <port name="out" element="load"/>
  <port name="gain" default="1"/>
  <Sf id="load" flow="0"/>
  <one id="j"/>
  <R id="damper" resistance="c*gain"/>
  <bond id="b1" from="j" to="load"/>
  <bond id="b2" from="j" to="damper"/>
</bondgraph>
