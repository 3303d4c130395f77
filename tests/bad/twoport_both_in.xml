<!-- expect: 5: TF 'tf1': needs one bond in and one bond out; bonds b2 and b3 both point into it -->
<bondgraph>
  <Se id="u1" effort="1"/>
  <Sf id="u2" flow="1"/>
  <TF id="tf1" modulus="2"/>
  <bond id="b2" from="u1" to="tf1"/>
  <bond id="b3" from="u2" to="tf1"/>
</bondgraph>
