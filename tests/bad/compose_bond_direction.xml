<!-- expect: 5: bond 'bd': power port 'mass.drive' takes power in, so the bond must be drawn to it [load] -->
<bondgraph>
  <instance name="mass" file="../models/parts/mass.xml"/>
  <R id="damper" resistance="0.8"/>
  <bond id="bd" from="mass.drive" to="damper"/>
</bondgraph>
