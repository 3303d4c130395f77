<?xml version="1.0"?>
<!-- A composite's own R joined to an instance's power port by a bond of the composite, and a
     mass behind a re-exported port joined by <connect>: each coasts against its damper,
     p(t) = p0 exp(-c t / m). -->
<bondgraph name="compose_own_element">
  <parameter name="c" value="0.8"/>
  <instance name="mass" file="parts/mass.xml">
    <set name="p0" value="1.5"/>
  </instance>
  <R id="damper" resistance="c"/>
  <bond id="b_damp" from="damper" to="mass.drive"/>
  <instance name="wrapped" file="parts/mass_wrap.xml"/>
  <instance name="damp" file="parts/damper.xml">
    <set name="c" value="2*c"/>
  </instance>
  <connect from="damp.out" to="wrapped.drive"/>
</bondgraph>
