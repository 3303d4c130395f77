<!-- expect: 3: integral 'z': attribute 'rate': function 'if' takes 3 arguments, got 2 -->
<bondgraph>
  <integral name="z" rate="if(t > 1, 1)"/>
</bondgraph>
