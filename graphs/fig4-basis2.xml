<?xml version="1.0"?>
<!-- Fig. 4 of Duindam, Blankenstein, Stramigioli: the controller (graphs/controller.xml)
     attached to the snakeboard in the second (Fig. 3) momentum basis (fig3.xml). The board's torso and
     wheel ports meet the controller's; the board's wheel angle phi modulates the controller's
     MTF. The inputs of the board are replaced by the controller, so the loop is closed and
     conserves H + kt xt^2/2 + kw phi^2/2 (the H column). Defaults: the note's numbers, from rest
     with phi(0) = 0.3 and xt(0) = 1: the board travels about 7.8 m in 30 s.

     The same command line drives graphs/fig4.xml and graphs/fig4-basis2.xml:
       bond simulate graphs/fig4.xml -t 30 -p m=6 -p kw=2 -->
<bondgraph name="fig4-basis2">
  <!-- the board -->
  <parameter name="m" value="4" unit="kg"/>
  <parameter name="r" value="0.5" unit="m"/>
  <parameter name="Jt" value="0.2" unit="kg m^2"/>
  <parameter name="Jw" value="0.05" unit="kg m^2"/>
  <!-- initial pose, and momenta in the first basis (as in the board files) -->
  <parameter name="x0" value="0" unit="m"/>
  <parameter name="y0" value="0" unit="m"/>
  <parameter name="theta0" value="0" unit="rad"/>
  <parameter name="psi0" value="0" unit="rad"/>
  <parameter name="phi0" value="0.3" unit="rad"/>
  <parameter name="a1_0" value="0" unit="kg^0.5 m/s"/>
  <parameter name="a2_0" value="0" unit="kg m^2/s"/>
  <parameter name="a3_0" value="0" unit="kg m^2/s"/>
  <!-- the controller -->
  <parameter name="kw" value="2" unit="N m/rad"/>
  <parameter name="kt" value="1" unit="N/m"/>
  <parameter name="a" value="1" unit="1"/>
  <parameter name="xt0" value="1" unit="m"/>

  <instance name="board" file="fig3.xml">
    <set name="m" value="m"/>
    <set name="r" value="r"/>
    <set name="Jt" value="Jt"/>
    <set name="Jw" value="Jw"/>
    <set name="x0" value="x0"/>
    <set name="y0" value="y0"/>
    <set name="theta0" value="theta0"/>
    <set name="psi0" value="psi0"/>
    <set name="phi0" value="phi0"/>
    <set name="a1_0" value="a1_0"/>
    <set name="a2_0" value="a2_0"/>
    <set name="a3_0" value="a3_0"/>
  </instance>
  <instance name="controller" file="controller.xml">
    <set name="kw" value="kw"/>
    <set name="kt" value="kt"/>
    <set name="a" value="a"/>
    <set name="xt0" value="xt0"/>
    <set name="phi0" value="phi0"/>
  </instance>

  <connect from="controller.torso" to="board.torso"/>
  <connect from="controller.wheel" to="board.wheel"/>
  <connect from="board.phi" to="controller.phi"/>

  <output name="distance" value="sqrt((board.x - x0)^2 + (board.y - y0)^2)"/>
</bondgraph>
