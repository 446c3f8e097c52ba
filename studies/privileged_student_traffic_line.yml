# The privileged student in traffic, arm `traffic_student_line` (scripts/traffic_student_line.sh):
# the shipped arm's towns, traffic and inputs (studies/privileged_student_traffic_lights.yml,
# hazard weight 5) with the route path on the scripted driver's driving line
# (route.path_line: driving; scripts/path_label_check.py).
net: {procedural: {seeds: [0, 63], ranges: {traffic_lights: 0.5}}}
route: {enabled: true, path_line: driving}
observation: {latent_extras: [command, route_points, route_path, route_path_near, affordances]}
traffic: {mix: [0, 5, 15], pedestrians: auto, pedestrian_density: 10.0}
