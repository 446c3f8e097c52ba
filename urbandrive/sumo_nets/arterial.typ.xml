<?xml version="1.0" encoding="UTF-8"?>
<!-- arterial: edge types. Written by scripts/towns/plain.py -->
<types xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/types_file.xsd">
    <type id="avenue3" numLanes="3" speed="13.89" priority="3"/>
    <type id="avenue2" numLanes="2" speed="13.89" priority="2"/>
    <type id="local" numLanes="1" speed="8.33" priority="1"/>
</types>
