<!-- expect: 3: parameter 'x': unit 'furlong': unknown unit 'furlong' [load] -->
<bondgraph>
  <parameter name="x" value="1" unit="furlong"/>
</bondgraph>
