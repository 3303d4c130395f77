<bondgraph name="units">
  <parameter name="V" value="5" unit="V"/>
  <parameter name="Rs" value="12" unit="Ohm"/>
  <parameter name="L" value="0.5" unit="V s/A"/>
  <parameter name="Cap" value="0.02" unit="A s/V"/>
  <parameter name="h" value="2" unit="kg^0.5 m/s"/>
  <parameter name="c" value="1" unit="J/(kg K)"/>
  <parameter name="w" value="3" unit="rad/s"/>
  <parameter name="tau" value="Rs*Cap + L/Rs"/>
  <MSe id="source" effort="V*sin(w*t)"/>
  <one id="loop"/>
  <I id="inductor" inertance="L" state="lambda"/>
  <C id="capacitor" capacitance="Cap" state="q" init="Cap*V"/>
  <R id="resistor" resistance="Rs"/>
  <bond id="b1" from="source" to="loop"/>
  <bond id="b2" from="loop" to="inductor"/>
  <bond id="b3" from="loop" to="capacitor"/>
  <bond id="b4" from="loop" to="resistor"/>
  <output name="i" value="flow(b2)"/>
</bondgraph>
