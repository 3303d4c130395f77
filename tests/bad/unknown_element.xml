<!-- expect: 4: unknown element type 'Q' (known: Se, Sf, MSe, MSf, I, C, R, TF, GY, MTF, MGY, zero, one, parameter, signal, output, integral, bond, port, instance, connect, field, table) -->
<bondgraph>
  <Se id="u1" effort="1"/>
  <Q id="q1"/>
  <bond id="b1" from="u1" to="q1"/>
</bondgraph>
