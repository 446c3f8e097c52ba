# The privileged student in traffic, arm `traffic_student_path` (scripts/traffic_student_path.sh):
# the shipped arm's towns, traffic and inputs (studies/privileged_student_traffic_line.yml)
# with the path_obstacle extra beside the affordances: the nearest vehicle or walker on the
# route's driving line by geometry, as the scripted driver finds what it follows
# (urbandrive/affordances.py). The lane-based lead gap of the affordances missed the cars
# the teacher braked for in the shielded student's collisions on bologna_acosta
# (results/traffic_ship/trace_traffic_student_std_shield_bologna_acosta_dense.txt).
net: {procedural: {seeds: [0, 63], ranges: {traffic_lights: 0.5}}}
route: {enabled: true, path_line: driving}
observation: {latent_extras: [command, route_points, route_path, route_path_near, affordances,
                              path_obstacle]}
traffic: {mix: [0, 5, 15], pedestrians: auto, pedestrian_density: 10.0}
