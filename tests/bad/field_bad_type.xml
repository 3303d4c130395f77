<!-- expect: 3: field 'f': port 'y': type 'R' is neither C nor I -->
<bondgraph>
  <field type="C" id="f" energy="x^2/2 + y^2/2">
    <port state="x"/>
    <port state="y" type="R"/>
  </field>
</bondgraph>
