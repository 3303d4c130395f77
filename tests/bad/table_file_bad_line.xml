<!-- expect: 3: road_bad_line.csv' line 3: 'zero' is not a number -->
<bondgraph>
  <table name="road" file="parts/road_bad_line.csv"/>
  <integral name="z" rate="table(road, t)"/>
</bondgraph>
