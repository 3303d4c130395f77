<!-- expect: 8: output 'v': the value is m/s, where it is used it is N -->
<bondgraph>
  <parameter name="m" value="2" unit="kg"/>
  <parameter name="F0" value="1" unit="N"/>
  <Se id="f" effort="F0"/><one id="j"/><I id="mass" inertance="m" state="p"/>
  <bond id="b1" from="f" to="j"/>
  <bond id="b2" from="j" to="mass"/>
  <output name="v" value="flow(b2)" unit="N"/>
</bondgraph>
