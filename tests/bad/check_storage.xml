<!-- expect: 3: I 'm': give either 'inertance' or 'energy', not both -->
<bondgraph>
  <I id="m" inertance="1" energy="m^2/2"/>
  <Se id="u1" effort="1"/>
  <bond id="b1" from="u1" to="m"/>
</bondgraph>
