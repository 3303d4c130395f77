<!-- expect: 4: integral 'z': attribute 'rate': table() takes a table name and an argument -->
<bondgraph>
  <table name="road" points="0 0  1 1"/>
  <integral name="z" rate="table(road)"/>
</bondgraph>
