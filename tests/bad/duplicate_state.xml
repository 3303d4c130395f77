<!-- expect: 4: duplicate name 'mass' (first defined at line 3) -->
<bondgraph>
  <parameter name="mass" value="2"/>
  <I id="mass" inertance="mass"/>
  <Se id="u1" effort="1"/>
  <bond id="b1" from="u1" to="mass"/>
</bondgraph>
