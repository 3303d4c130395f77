<!-- expect: 3: table 'road': x must increase -->
<bondgraph>
  <table name="road" points="0 0  2 1  1 0"/>
  <integral name="z" rate="table(road, t)"/>
</bondgraph>
