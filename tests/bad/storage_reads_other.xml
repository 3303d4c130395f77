<!-- expect: 3: C 'c1': its energy reads the state 'y' of C 'c2' (line 4): a storage law reads only its own state; write the two as one <field> -->
<bondgraph>
  <C id="c1" energy="x^2/(2*(1 + y))" state="x" init="1"/>
  <C id="c2" capacitance="1" state="y"/>
  <zero id="j"/>
  <bond id="b1" from="j" to="c1"/>
  <bond id="b2" from="j" to="c2"/>
</bondgraph>
