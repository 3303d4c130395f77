<!-- expect: 5: parameter 'p': adds kg and N [load] -->
<bondgraph>
  <parameter name="m" value="2" unit="kg"/>
  <parameter name="F" value="1" unit="N"/>
  <parameter name="p" value="m + F"/>
</bondgraph>
