<!-- expect: 4: duplicate name 'k' (first defined at line 3) -->
<bondgraph>
  <parameter name="k" value="1"/>
  <signal name="k" value="2*t"/>
</bondgraph>
