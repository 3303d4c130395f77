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
