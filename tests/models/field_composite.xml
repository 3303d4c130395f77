<?xml version="1.0"?>
<!-- field_loop.xml as a composition: the field inside parts/field_cap.xml, the coil and the
     mass inside parts/field_loads.xml, joined port to port: the same equations and the same
     run as the flat file. -->
<bondgraph name="field_composite">
  <instance name="cap" file="parts/field_cap.xml"/>
  <instance name="loads" file="parts/field_loads.xml"/>
  <connect from="loads.coil_port" to="cap.charge"/>
  <connect from="loads.mass_port" to="cap.gap"/>
</bondgraph>
