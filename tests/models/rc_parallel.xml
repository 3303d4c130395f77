<?xml version="1.0"?>
<!-- A current source I0 feeding a capacitor and a resistor in parallel (one 0-junction: one
     voltage, currents add up). C de/dt = I0 - e/R, so e(t) = I0 R + (e(0) - I0 R) exp(-t/(R C)).
     Used by tests/test_sim.c and tests/test_causality.c. -->
<bondgraph name="rc_parallel">
  <parameter name="I0" value="0.002" unit="A"/>
  <parameter name="Rp" value="1000" unit="ohm"/>
  <parameter name="Cp" value="0.001" unit="F"/>
  <parameter name="q0" value="0.004" unit="C"/>

  <Sf id="source" flow="I0" label="Sf: I0"/>
  <zero id="node" label="0"/>
  <C id="cap" capacitance="Cp" state="q" init="q0" label="C: C"/>
  <R id="res" resistance="Rp" label="R: R"/>

  <bond id="b1" from="source" to="node"/>
  <bond id="b2" from="node" to="cap"/>
  <bond id="b3" from="node" to="res"/>

  <output name="voltage" value="effort(b2)"/>
</bondgraph>
