<bondgraph name="nested">
  <instance name="outer" file="a.xml"/>
</bondgraph>
-->8--
<bondgraph name="a">
  <instance name="other" file="b.xml"/>
</bondgraph>
-->8--
<bondgraph name="b">
  <instance name="back" file="a.xml"/>
</bondgraph>