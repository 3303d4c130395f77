<!-- expect: 5: 1-junction 'j1': bonds b1 and b2 both impose flow -->
<bondgraph>
  <Sf id="s1" flow="1"/>
  <Sf id="s2" flow="2"/>
  <one id="j1"/>
  <R id="r1" resistance="1"/>
  <bond id="b1" from="s1" to="j1"/>
  <bond id="b2" from="s2" to="j1"/>
  <bond id="b3" from="j1" to="r1"/>
</bondgraph>
