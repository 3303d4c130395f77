<!-- expect: 4: I 'mass': attribute 'energy': unknown name 'alpha9' (column 3) -->
<bondgraph>
  <Se id="u1" effort="1"/>
  <I id="mass" energy="p*alpha9" state="p"/>
  <bond id="b1" from="u1" to="mass"/>
</bondgraph>
