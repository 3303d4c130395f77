<!-- expect: 3: integral 'z': attribute 'rate': function 'sat' takes 3 arguments, got 2 -->
<bondgraph>
  <integral name="z" rate="sat(t, 0)"/>
</bondgraph>
