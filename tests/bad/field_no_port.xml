<!-- expect: 3: field 'f': no <port>: a field has one per state -->
<bondgraph>
  <field type="C" id="f" energy="x^2/2"/>
</bondgraph>
