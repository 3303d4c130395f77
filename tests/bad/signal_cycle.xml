<!-- expect: 4: signal 'y1': defined in terms of itself (y1 -> y2 -> y3 -> y1) -->
<bondgraph>
  <signal name="y0" value="t"/>
  <signal name="y1" value="y2 + y0"/>
  <signal name="y2" value="2*y3"/>
  <output name="y3" value="sin(y1)"/>
</bondgraph>
