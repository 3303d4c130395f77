<?xml version="1.0"?>
<bondgraph name="broken">
  <I id="mass" inertance="m"/>
</bondgraph>
