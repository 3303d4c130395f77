<!-- expect: 3: table 'road': give exactly one of 'points' and 'file' -->
<bondgraph>
  <table name="road"/>
  <integral name="z" rate="table(road, t)"/>
</bondgraph>
