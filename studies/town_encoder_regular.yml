# Held-out frames for the town encoder's traffic probes (studies/town_encoder_traffic.sh):
# regular traffic, the benchmark's level (5 vehicles / km of lane).
traffic: {vehicles: auto, density: 5.0}
