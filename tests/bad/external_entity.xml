<!-- expect: 2: DTDs and entities are not allowed -->
<!DOCTYPE bondgraph [
  <!ENTITY xxe SYSTEM "file:///etc/passwd">
]>
<bondgraph name="&xxe;">
  <parameter name="k" value="1"/>
</bondgraph>
