<!-- expect: 4: integral 'z': attribute 'rate': unknown table 'rood' -->
<bondgraph>
  <table name="road" points="0 0  1 1"/>
  <integral name="z" rate="table(rood, t)"/>
</bondgraph>
