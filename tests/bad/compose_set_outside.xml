<!-- expect: 4: connect 'a.b': unexpected element <set> inside it -->
<bondgraph name="set_outside">
  <instance name="board" file="parts/board.xml"/>
  <connect from="a.b" to="c.d"><set name="m" value="1"/></connect>
</bondgraph>
