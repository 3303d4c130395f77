<bondgraph>
  <parameter name="m" value="2" unit="kg"/>
  <parameter name="F0" value="1" unit="N"/>
  <signal name="push" value="F0*if(t &lt; 1, 1, 0)" unit="N"/>
  <Se id="f" effort="push"/><one id="j"/><I id="mass" inertance="m" state="p"/>
  <bond id="b1" from="f" to="j"/><bond id="b2" from="j" to="mass"/>
  <output name="v" value="flow(b2)" unit="m/s"/>
  <integral name="x" rate="flow(b2)" unit="m"/>
</bondgraph>
