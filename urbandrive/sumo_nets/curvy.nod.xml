<?xml version="1.0" encoding="UTF-8"?>
<!-- curvy: winding one-lane roads, two roundabouts, ~900 x 780 m
     Written by scripts/towns/plain.py - edit that module, not this file. -->

<nodes xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/nodes_file.xsd">
    <node id="rb_e" x="477.73" y="376.10" type="priority"/>
    <node id="rb_n" x="453.90" y="407.73" type="priority"/>
    <node id="rb_w" x="422.27" y="383.90" type="priority"/>
    <node id="rb_s" x="446.10" y="352.27" type="priority"/>
    <node id="N" x="420.00" y="770.00" type="priority"/>
    <node id="S" x="480.00" y="0.00" type="priority"/>
    <node id="W" x="0.00" y="360.00" type="priority"/>
    <node id="NE" x="770.00" y="690.00" type="priority"/>
    <node id="SE" x="810.00" y="70.00" type="priority"/>
    <node id="SW" x="90.00" y="60.00" type="priority"/>
    <node id="NW" x="70.00" y="700.00" type="priority"/>
    <node id="rbE_ne" x="866.53" y="419.70" type="priority"/>
    <node id="rbE_w" x="850.00" y="400.00" type="priority"/>
    <node id="rbE_se" x="864.82" y="380.68" type="priority"/>
    <node id="Mn" x="436.95" y="588.86" type="priority"/>
    <node id="Me" x="663.86" y="388.05" type="priority"/>
    <node id="Ms" x="463.05" y="176.14" type="priority"/>
    <node id="Mw" x="211.14" y="371.95" type="priority"/>
    <node id="Mnw" x="284.08" y="530.69" type="priority"/>
    <node id="Mse" x="605.21" y="239.81" type="priority"/>
</nodes>
