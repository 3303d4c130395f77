<?xml version="1.0"?>
<!-- A part: a damper of coefficient c*gain at the power port "out" (standalone: held still);
     gain is a signal input, 1 unless connected. -->
<bondgraph name="damper">
  <parameter name="c" value="0.5"/>
  <port name="out" element="hold"/>
  <port name="gain" default="1"/>
  <Sf id="hold" flow="0"/>
  <one id="j"/>
  <R id="R" resistance="c*gain"/>
  <bond id="b_out" from="j" to="hold"/>
  <bond id="b_r" from="j" to="R"/>
</bondgraph>
