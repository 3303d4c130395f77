<!-- expect: 4: 0-junction 'j': a junction with one bond (b1); it joins two or more [load] -->
<bondgraph>
  <Sf id="u" flow="1"/>
  <zero id="j"/>
  <bond id="b1" from="u" to="j"/>
</bondgraph>
