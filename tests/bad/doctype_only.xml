<!-- expect: 2: DTDs and entities are not allowed -->
<!DOCTYPE bondgraph SYSTEM "http://example.com/bondgraph.dtd">
<bondgraph/>
