<!-- expect: 4: table 'road': declared twice -->
<bondgraph>
  <table name="road" points="0 0  1 1"/>
  <table name="road" points="0 0  1 2"/>
  <integral name="z" rate="table(road, t)"/>
</bondgraph>
