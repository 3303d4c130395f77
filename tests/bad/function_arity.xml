<!-- expect: 3: 'sin' takes 1 argument -->
<bondgraph>
  <parameter name="w" value="sin(1, 2)"/>
</bondgraph>
