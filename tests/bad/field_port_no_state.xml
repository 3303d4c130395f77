<!-- expect: 3: field 'f': a port needs attribute 'state' -->
<bondgraph>
  <field type="C" id="f" energy="x^2/2">
    <port id="fx"/>
  </field>
</bondgraph>
