<!-- expect: 7: GY 'motor': the modulus gives port 1 an effort of W, its bond carries V [load] -->
<bondgraph>
  <parameter name="V" value="12" unit="V"/>
  <parameter name="K" value="0.01" unit="N m"/>
  <parameter name="J" value="0.01" unit="kg m^2"/>
  <Se id="supply" effort="V"/>
  <GY id="motor" modulus="K"/>
  <I id="rotor" inertance="J"/>
  <bond id="b1" from="supply" to="motor"/>
  <bond id="b2" from="motor" to="rotor"/>
</bondgraph>
