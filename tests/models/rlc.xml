<?xml version="1.0"?>
<!-- Series RLC circuit switched onto a constant voltage V at t = 0, from rest (q = 0, i = 0).
     Overdamped with these numbers: sigma = R/(2L) = 12, w0^2 = 1/(LC) = 100, so the
     characteristic roots are s = -12 +- sqrt(44), both real.
     Used by tests/test_sim.c (closed form) and tests/test_causality.c (strokes). -->
<bondgraph name="rlc">
  <parameter name="V" value="5" unit="V"/>
  <parameter name="Rs" value="12" unit="ohm"/>
  <parameter name="L" value="0.5" unit="H"/>
  <parameter name="Cap" value="0.02" unit="F"/>

  <Se id="source" effort="V" label="Se: V"/>
  <one id="loop" label="1"/>
  <I id="inductor" inertance="L" state="lambda" label="I: L"/>
  <C id="capacitor" capacitance="Cap" state="q" label="C: C"/>
  <R id="resistor" resistance="Rs" label="R: R"/>

  <bond id="b1" from="source" to="loop"/>
  <bond id="b2" from="loop" to="inductor"/>
  <bond id="b3" from="loop" to="capacitor"/>
  <bond id="b4" from="loop" to="resistor"/>

  <output name="current" value="flow(b2)"/>
  <output name="v_cap" value="effort(b3)"/>
</bondgraph>
