<?xml version="1.0" encoding="UTF-8"?>
<!-- arterial: two multi-lane arterials crossing a one-lane side-street grid, ~900 x 700 m
     Written by scripts/towns/plain.py - edit that module, not this file. -->

<nodes xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/nodes_file.xsd">
    <node id="n0_0" x="0.00" y="0.00" type="priority"/>
    <node id="n0_1" x="0.00" y="180.00" type="priority"/>
    <node id="n0_2" x="0.00" y="350.00" type="priority"/>
    <node id="n0_3" x="0.00" y="520.00" type="priority"/>
    <node id="n0_4" x="0.00" y="700.00" type="priority"/>
    <node id="n1_0" x="140.00" y="0.00" type="priority"/>
    <node id="n1_1" x="140.00" y="180.00" type="priority"/>
    <node id="n1_2s" x="140.00" y="350.00" type="priority"/>
    <node id="n1_2n" x="185.00" y="350.00" type="priority"/>
    <node id="n1_3" x="185.00" y="520.00" type="priority"/>
    <node id="n1_4" x="185.00" y="700.00" type="priority"/>
    <node id="n2_0" x="300.00" y="0.00" type="priority"/>
    <node id="n2_1" x="300.00" y="180.00" type="priority"/>
    <node id="n2_2s" x="300.00" y="350.00" type="priority"/>
    <node id="n2_3" x="300.00" y="520.00" type="priority"/>
    <node id="n2_4" x="300.00" y="700.00" type="priority"/>
    <node id="n3_0" x="450.00" y="0.00" type="priority"/>
    <node id="n3_1" x="450.00" y="180.00" type="priority"/>
    <node id="n3_2" x="450.00" y="350.00" type="priority"/>
    <node id="n3_3" x="450.00" y="520.00" type="priority"/>
    <node id="n3_4" x="450.00" y="700.00" type="priority"/>
    <node id="n4_0" x="610.00" y="0.00" type="priority"/>
    <node id="n4_1" x="610.00" y="180.00" type="priority"/>
    <node id="n4_2s" x="610.00" y="350.00" type="priority"/>
    <node id="n4_2n" x="560.00" y="350.00" type="priority"/>
    <node id="n4_3" x="560.00" y="520.00" type="priority"/>
    <node id="n4_4" x="560.00" y="700.00" type="priority"/>
    <node id="n5_0" x="760.00" y="0.00" type="priority"/>
    <node id="n5_1" x="760.00" y="180.00" type="priority"/>
    <node id="n5_2s" x="760.00" y="350.00" type="priority"/>
    <node id="n5_2n" x="800.00" y="350.00" type="priority"/>
    <node id="n5_3" x="800.00" y="520.00" type="priority"/>
    <node id="n5_4" x="800.00" y="700.00" type="priority"/>
    <node id="n6_0" x="900.00" y="0.00" type="priority"/>
    <node id="n6_1" x="900.00" y="180.00" type="priority"/>
    <node id="n6_2" x="900.00" y="350.00" type="priority"/>
    <node id="n6_3" x="900.00" y="520.00" type="priority"/>
    <node id="n6_4" x="900.00" y="700.00" type="priority"/>
</nodes>
