<!-- expect: 3: port 'drive': its stand-in 1-junction 'j' must be a one-port element -->
<bondgraph name="port_bad_element">
  <port name="drive" element="j"/>
  <Se id="u" effort="1"/><one id="j"/><I id="m" inertance="1"/>
  <bond id="b1" from="u" to="j"/><bond id="b2" from="j" to="m"/>
</bondgraph>
