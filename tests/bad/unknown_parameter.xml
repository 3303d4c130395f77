<!-- expect: 3: parameter 'w': unknown name 'kk' -->
<bondgraph>
  <parameter name="w" value="sqrt(kk)"/>
</bondgraph>
