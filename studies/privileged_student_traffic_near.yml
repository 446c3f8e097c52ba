# The privileged student in traffic, fifth arm (scripts/traffic_student_near.sh): the
# second arm's towns and traffic (studies/privileged_student_traffic_lights.yml), with the
# affordances_near extra beside the affordances: the stop line, the lead vehicle and the
# junction in a near encoding, and the deceleration each needs, since the earlier arms
# braked late for them.
net: {procedural: {seeds: [0, 63], ranges: {traffic_lights: 0.5}}}
route: {enabled: true, path_line: centre}  # as its runs had (before 2026-12-24)
observation: {latent_extras: [command, route_points, route_path, route_path_near, affordances,
                              affordances_near]}
traffic: {mix: [0, 5, 15], pedestrians: auto, pedestrian_density: 10.0}
