# The privileged diagnostic of distillation in traffic (scripts/traffic_student.sh): the
# fourth arm's inputs (studies/privileged_student_afford.yml: the route, its path, the
# per-frame affordances, now with give_way and crossing_busy) in a traffic mix of the
# benchmark's densities (each reset draws 0, 5 or 15 vehicles per km of lane), with the
# regular level's pedestrians where the town has sidewalks. The teacher is the scripted
# driver, which gives way by SUMO's right of way and waits for pedestrians; SUMO holds
# the ego's route, so its vehicles give way to the ego.
route: {enabled: true, path_line: centre}  # as its runs had (before 2026-12-24)
observation: {latent_extras: [command, route_points, route_path, route_path_near, affordances]}
traffic: {mix: [0, 5, 15], pedestrians: auto, pedestrian_density: 10.0}
