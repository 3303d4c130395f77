<?xml version="1.0"?>
<!-- A lossless mass-spring driven by a modulated effort source A sin(w t). No R: every joule the
     source puts in (the integral "work" of effort times flow on its bond) is stored, so
     H(t) - H(0) = work(t). w differs from the natural frequency sqrt(k/m) = 2 (no resonance).
     Used by tests/test_sim.c. -->
<bondgraph name="driven_oscillator">
  <parameter name="m" value="0.5" unit="kg"/>
  <parameter name="k" value="2" unit="N/m"/>
  <parameter name="A" value="0.7" unit="N"/>
  <parameter name="w" value="1" unit="rad/s"/>
  <parameter name="x0" value="0.05" unit="m"/>
  <parameter name="p0" value="-0.1" unit="kg m/s"/>

  <MSe id="drive" effort="A*sin(w*t)" label="MSe: A sin(w t)"/>
  <one id="v" label="1"/>
  <I id="mass" inertance="m" state="p" init="p0" label="I: m"/>
  <C id="spring" capacitance="1/k" state="x" init="x0" label="C: 1/k"/>

  <bond id="b1" from="drive" to="v"/>
  <bond id="b2" from="v" to="mass"/>
  <bond id="b3" from="v" to="spring"/>

  <integral name="work" rate="effort(b1)*flow(b1)" init="0"/>
</bondgraph>
