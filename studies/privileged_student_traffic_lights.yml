# The privileged student in traffic, second arm (scripts/traffic_student_lights.sh): the
# first arm's inputs and traffic (studies/privileged_student_traffic.yml), on procedural
# towns 0-63 drawn with traffic lights at every junction in half of them, since the
# first arm's towns had none and it ran red lights.
net: {procedural: {seeds: [0, 63], ranges: {traffic_lights: 0.5}}}
route: {enabled: true, path_line: centre}  # as its runs had (before 2026-12-24)
observation: {latent_extras: [command, route_points, route_path, route_path_near, affordances]}
traffic: {mix: [0, 5, 15], pedestrians: auto, pedestrian_density: 10.0}
