<!-- expect: 3: integral 'z': attribute 'rate': function 'pulse' takes 3 arguments, got 2 -->
<bondgraph>
  <integral name="z" rate="pulse(t, 1)"/>
</bondgraph>
