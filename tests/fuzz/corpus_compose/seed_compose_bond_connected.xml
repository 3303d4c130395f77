<!-- expect: 7: bond 'bd': port 'mass.drive' is already connected (line 6) [load] -->
<bondgraph>
  <instance name="mass" file="a.xml"/>
  <instance name="damp" file="b.xml"/>
  <R id="damper" resistance="0.8"/>
  <connect from="damp.out" to="mass.drive"/>
  <bond id="bd" from="damper" to="mass.drive"/>
</bondgraph>

-->8--
<?xml version="1.0"?>
<!-- A part: a mass with momentum p, driven at the power port "drive" (standalone: no force). -->
<bondgraph name="mass">
  <parameter name="m" value="2"/>
  <parameter name="p0" value="1"/>
  <port name="drive" element="force"/>
  <port name="speed" value="p/m"/>
  <Se id="force" effort="0"/>
  <I id="body" inertance="m" state="p" init="p0"/>
  <bond id="b_drive" from="force" to="body"/>
  <output name="v" value="flow(b_drive)"/>
</bondgraph>

-->8--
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
