<!-- expect: 8: output 'H': 'H' is a reserved column name (the result has its own) [load] -->
<!-- expect: 6: C 'cap': 'E_err' is a reserved column name (the result has its own) [load] -->
<!-- expect: 9: signal 'P_diss': 'P_diss' is a reserved column name (the result has its own) [load] -->
<bondgraph>
  <zero id="j"/>
  <C id="cap" capacitance="1" state="E_err"/>
  <R id="res" resistance="1"/>
  <output name="H" value="1"/>
  <signal name="P_diss" value="2"/>
  <bond id="b1" from="j" to="cap"/>
  <bond id="b2" from="j" to="res"/>
</bondgraph>
