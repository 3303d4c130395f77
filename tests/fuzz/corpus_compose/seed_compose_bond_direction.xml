<!-- expect: 5: bond 'bd': power port 'mass.drive' takes power in, so the bond must be drawn to it [load] -->
<bondgraph>
  <instance name="mass" file="a.xml"/>
  <R id="damper" resistance="0.8"/>
  <bond id="bd" from="mass.drive" to="damper"/>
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
