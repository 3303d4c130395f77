<?xml version="1.0"?>
<!-- Random graph 6 of tests/test_random.c: C1 is in derivative causality, so the energy audit's
     power reads the rate of C0's charge. With cj alone in E's row of the iteration matrix,
     Newton's correction for E lagged by cj dP/dy' dy every iteration and IDA gave up near
     t = 0.0035 (IDA_TOO_MUCH_WORK); with the full row it takes a few hundred steps. -->
<bondgraph name="random">
  <zero id="J0"/>
  <one id="J1"/>
  <zero id="J2"/>
  <one id="J3"/>
  <one id="J4"/>
  <parameter name="T0_n" value="2.62429"/>
  <TF id="T0" modulus="T0_n"/>
  <bond id="b0" from="J1" to="T0"/>
  <bond id="b1" from="T0" to="J0"/>
  <output name="La0" value="effort(b0)"/>
  <output name="Lb0" value="T0_n*effort(b1)"/>
  <output name="La1" value="flow(b1)"/>
  <output name="Lb1" value="T0_n*flow(b0)"/>
  <bond id="b2" from="J0" to="J2"/>
  <bond id="b3" from="J3" to="J0"/>
  <bond id="b4" from="J1" to="J4"/>
  <bond id="b5" from="J3" to="S0"/>
  <parameter name="S0_A" value="1.32902"/>
  <parameter name="S0_w" value="1.14047"/>
  <parameter name="S0_p" value="5.58779"/>
  <parameter name="S0_B" value="-0.326579"/>
  <Se id="S0" effort="S0_A*sin(S0_w*t + S0_p) + S0_B"/>
  <output name="La2" value="effort(b5)"/>
  <output name="Lb2" value="S0_A*sin(S0_w*t + S0_p) + S0_B"/>
  <bond id="b6" from="J0" to="S1"/>
  <parameter name="S1_A" value="0.88119"/>
  <parameter name="S1_w" value="1.0994"/>
  <parameter name="S1_p" value="4.91012"/>
  <parameter name="S1_B" value="0.414143"/>
  <Se id="S1" effort="S1_A*sin(S1_w*t + S1_p) + S1_B"/>
  <output name="La3" value="effort(b6)"/>
  <output name="Lb3" value="S1_A*sin(S1_w*t + S1_p) + S1_B"/>
  <bond id="b7" from="I0" to="J2"/>
  <parameter name="I0_m" value="1.56934"/>
  <I id="I0" inertance="I0_m" state="I0_p" init="0.919058"/>
  <output name="La4" value="(-flow(b7))"/>
  <output name="Lb4" value="I0_p/I0_m"/>
  <bond id="b8" from="J3" to="R0"/>
  <parameter name="R0_r" value="1.66641"/>
  <R id="R0" resistance="R0_r"/>
  <output name="La5" value="effort(b8)"/>
  <output name="Lb5" value="R0_r*flow(b8)"/>
  <bond id="b9" from="J3" to="I1"/>
  <parameter name="I1_m" value="2.30463"/>
  <I id="I1" inertance="I1_m" state="I1_p" init="-0.404557"/>
  <output name="La6" value="flow(b9)"/>
  <output name="Lb6" value="I1_p/I1_m"/>
  <bond id="b10" from="C0" to="J4"/>
  <parameter name="C0_c" value="2.46196"/>
  <C id="C0" capacitance="C0_c" state="C0_q" init="-0.261115"/>
  <output name="La7" value="effort(b10)"/>
  <output name="Lb7" value="C0_q/C0_c"/>
  <bond id="b11" from="J4" to="C1"/>
  <parameter name="C1_c" value="2.2575"/>
  <C id="C1" capacitance="C1_c" state="C1_q" init="0.700656"/>
  <output name="La8" value="effort(b11)"/>
  <output name="Lb8" value="C1_q/C1_c"/>
  <output name="La9" value="effort(b2)"/>
  <output name="Lb9" value="effort(b1)"/>
  <output name="La10" value="effort(b3)"/>
  <output name="Lb10" value="effort(b1)"/>
  <output name="La11" value="effort(b6)"/>
  <output name="Lb11" value="effort(b1)"/>
  <output name="La12" value="flow(b1) + flow(b3)"/>
  <output name="Lb12" value="flow(b2) + flow(b6)"/>
  <output name="La13" value="flow(b4)"/>
  <output name="Lb13" value="flow(b0)"/>
  <output name="La14" value="0"/>
  <output name="Lb14" value="effort(b0) + effort(b4)"/>
  <output name="La15" value="effort(b7)"/>
  <output name="Lb15" value="effort(b2)"/>
  <output name="La16" value="flow(b2) + flow(b7)"/>
  <output name="Lb16" value="0"/>
  <output name="La17" value="flow(b5)"/>
  <output name="Lb17" value="flow(b3)"/>
  <output name="La18" value="flow(b8)"/>
  <output name="Lb18" value="flow(b3)"/>
  <output name="La19" value="flow(b9)"/>
  <output name="Lb19" value="flow(b3)"/>
  <output name="La20" value="0"/>
  <output name="Lb20" value="effort(b3) + effort(b5) + effort(b8) + effort(b9)"/>
  <output name="La21" value="flow(b10)"/>
  <output name="Lb21" value="flow(b4)"/>
  <output name="La22" value="flow(b11)"/>
  <output name="Lb22" value="flow(b4)"/>
  <output name="La23" value="effort(b4) + effort(b10)"/>
  <output name="Lb23" value="effort(b11)"/>
  <integral name="work" rate="0 - effort(b5)*flow(b5) - effort(b6)*flow(b6)"/>
  <integral name="loss" rate="0 + effort(b8)*flow(b8)"/>
</bondgraph>
