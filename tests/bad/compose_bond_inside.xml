<!-- expect: 5: bond 'bd': 'mass.body' is inside instance 'mass', which has no power port 'body' (power ports: drive); a bond reaches an instance only at a port [load] -->
<bondgraph>
  <instance name="mass" file="../models/parts/mass.xml"/>
  <R id="damper" resistance="0.8"/>
  <bond id="bd" from="damper" to="mass.body"/>
</bondgraph>
