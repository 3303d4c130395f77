<!-- expect: 3: parameter 'a': defined in terms of itself (a -> b -> a) -->
<bondgraph>
  <parameter name="a" value="b + 1"/>
  <parameter name="b" value="2*a"/>
  <parameter name="c" value="a"/>
</bondgraph>
