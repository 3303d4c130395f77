<!-- expect: 5: MSe 'drive': attribute 'effort': sin of s: needs a dimensionless argument [load] -->
<bondgraph>
  <parameter name="A" value="0.7" unit="N"/>
  <parameter name="m" value="0.5" unit="kg"/>
  <MSe id="drive" effort="A*sin(t)"/>
  <I id="mass" inertance="m"/>
  <bond id="b1" from="drive" to="mass"/>
</bondgraph>
