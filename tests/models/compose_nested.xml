<?xml version="1.0"?>
<!-- A composite inside a composite: compose_linear.xml as one instance. -->
<bondgraph name="compose_nested">
  <instance name="inner" file="compose_linear.xml">
    <set name="c" value="0.4"/>
  </instance>
</bondgraph>
