<!-- expect: 2: root element is <graph>, expected <bondgraph> -->
<graph>
  <parameter name="k" value="1"/>
</graph>
