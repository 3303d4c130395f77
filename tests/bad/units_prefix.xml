<!-- expect: 3: parameter 'La': unit 'mH' is 0.001 H: values are read in SI units [load] -->
<bondgraph>
  <parameter name="La" value="500" unit="mH"/>
</bondgraph>
