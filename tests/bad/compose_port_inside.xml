<!-- expect: 6: port 'inner': 'mass.force' is inside instance 'mass', which has no power port 'force' (power ports: drive); a bond reaches an instance only at a port [load] -->
<bondgraph>
  <instance name="mass" file="../models/parts/mass.xml"/>
  <R id="damper" resistance="0.8"/>
  <bond id="bd" from="damper" to="mass.drive"/>
  <port name="inner" element="mass.force"/>
</bondgraph>
