<!-- expect: 3: signal 'y1': unknown bond 'b9' in flow(b9) -->
<bondgraph>
  <signal name="y1" value="2*flow(b9)"/>
</bondgraph>
