<!-- expect: 3: no_such_road.csv': No such file or directory -->
<bondgraph>
  <table name="road" file="parts/no_such_road.csv"/>
  <integral name="z" rate="table(road, t)"/>
</bondgraph>
