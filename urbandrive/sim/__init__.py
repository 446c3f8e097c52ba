"""Simulation backend: the road network, SUMO, and the ego's kinematics."""
