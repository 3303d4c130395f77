<!-- expect: 4: bond 'b1': connects element 'j1' to itself -->
<bondgraph>
  <one id="j1"/>
  <bond id="b1" from="j1" to="j1"/>
</bondgraph>
