<!-- expect: 3: I 'mass': unknown attribute 'mas' (allowed: id, label, inertance, energy, state, init) -->
<bondgraph>
  <I id="mass" mas="1"/>
</bondgraph>
