<!-- expect: 6: parameter 'k': unknown name 'kk' [load] -->
<!-- expect: 7: I 'm': unknown attribute 'mas' [load] -->
<!-- expect: 8: unknown element type 'Q' [load] -->
<!-- expect: 10: signal 's': [load] -->
<bondgraph>
  <parameter name="k" value="kk"/>
  <I id="m" inertance="1" mas="2"/>
  <Q id="q"/>
  <bond id="b1" from="m" to="q"/> <!-- q was rejected: no second error -->
  <signal name="s" value="1 +"/>
</bondgraph>
