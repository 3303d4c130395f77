<!-- expect: 5: bond 'bd': attribute 'from': 'mass.body' is not a valid id (a bond or port cannot reach inside an instance: join its ports with <connect>) [load] -->
<bondgraph>
  <instance name="mass" file="../models/parts/mass.xml"/>
  <R id="damper" resistance="0.8"/>
  <bond id="bd" from="mass.body" to="damper"/>
</bondgraph>
