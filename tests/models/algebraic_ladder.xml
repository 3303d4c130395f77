<?xml version="1.0"?>
<!-- An algebraic loop: a voltage source feeding r1 in series with r2 parallel to r3, no storage.
     Every bond variable follows from u1 through the resistors: the loop is broken at one
     variable, which the DAE solves for. Current through r1: u1 / (r1 + r2 r3 / (r2 + r3)). -->
<bondgraph>
  <Se id="u1" effort="1"/>
  <one id="j1"/>
  <R id="r1" resistance="1"/>
  <zero id="j0"/>
  <R id="r2" resistance="2"/>
  <R id="r3" resistance="3"/>
  <bond id="b1" from="u1" to="j1"/>
  <bond id="b2" from="j1" to="r1"/>
  <bond id="b3" from="j1" to="j0"/>
  <bond id="b4" from="j0" to="r2"/>
  <bond id="b5" from="j0" to="r3"/>
</bondgraph>
