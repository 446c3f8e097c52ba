# The privileged diagnostic of distillation, arm `line_dart` (scripts/privileged_student.sh
# line, with DART 0.1): afford_dart's inputs (studies/privileged_student_afford.yml), with
# the route path on the scripted driver's driving line (route.path_line: driving, the
# default since 2026-12-24). scripts/path_label_check.py found the centre-line path off
# the driver's aim where SUMO puts the front on a lane the centre has not reached,
# through lane changes and in tight bends.
route: {enabled: true, path_line: driving}
observation: {latent_extras: [command, route_points, route_path, route_path_near, affordances]}
