<!-- expect: 11: bond 'b1': unknown element 'sourse' (did you mean 'source'?) [load] -->
<!-- expect: 13: output 'vel': unknown bond 'b22' in flow(b22) (did you mean 'b2'?) (column 6) [load] -->
<!-- expect: 8: Se 'source': attribute 'effort': unknown name 'mas_kg' (did you mean 'mass_kg' or 'mass_k'?) (column 1) [load] -->
<!-- expect: 10: I 'mass': attribute 'inertance': unknown name 'masskg' (did you mean 'mass_kg' or 'mass_k'?) (column 1) [load] -->
<bondgraph>
  <parameter name="mass_kg" value="2"/>
  <parameter name="mass_k" value="8"/>
  <Se id="source" effort="mas_kg*mass_k"/>
  <one id="v"/>
  <I id="mass" inertance="masskg" state="p"/>
  <bond id="b1" from="sourse" to="v"/>
  <bond id="b2" from="v" to="mass"/>
  <output name="vel" value="flow(b22)"/>
</bondgraph>
