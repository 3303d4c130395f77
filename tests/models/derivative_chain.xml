<?xml version="1.0"?>
<!-- Derivative causality: two inertias on one 1-junction, pushed by an effort source. The
     second inertia's momentum follows from the first (m2 = 2 m1): it behaves as one inertia
     of 3, dm1/dt = u1/3. -->
<bondgraph>
  <Se id="u1" effort="1"/>
  <one id="j1"/>
  <I id="m1" inertance="1"/>
  <I id="m2" inertance="2"/>
  <bond id="b1" from="u1" to="j1"/>
  <bond id="b2" from="j1" to="m1"/>
  <bond id="b3" from="j1" to="m2"/>
</bondgraph>
