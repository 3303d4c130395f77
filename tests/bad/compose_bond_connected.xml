<!-- expect: 7: bond 'bd': port 'mass.drive' is already connected (line 6) [load] -->
<bondgraph>
  <instance name="mass" file="../models/parts/mass.xml"/>
  <instance name="damp" file="../models/parts/damper.xml"/>
  <R id="damper" resistance="0.8"/>
  <connect from="damp.out" to="mass.drive"/>
  <bond id="bd" from="damper" to="mass.drive"/>
</bondgraph>
