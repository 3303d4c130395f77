<bondgraph>
  <parameter name="F" value="0.1"/>
  <table name="road" points="0 0  1 0.5  2 0"/>
  <signal name="u" value="if(t &gt;= 1 and not(p &lt; 0) or t == 0, table(road, t), sat(t, 0, pulse(t, 1, 0.5)) + step(t - 2))"/>
  <Se id="push" effort="u"/>
  <I id="mass" inertance="1" state="p" init="0.84409715080670"/>
  <C id="spring" capacitance="1" state="q"/>
  <R id="friction" effort="F*sign(f)"/>
  <one id="j"/>
  <bond id="b1" from="j" to="mass"/>
  <bond id="b2" from="j" to="spring"/>
  <bond id="b4" from="push" to="j"/>
  <bond id="b3" from="j" to="friction"/>
</bondgraph>
