# The privileged diagnostic of distillation, fourth arm (scripts/privileged_student.sh
# afford): the third arm's inputs (studies/privileged_student_near.yml) and the per-frame
# affordances (urbandrive/affordances.py: lane pose, curvature, the next junction, the lead
# vehicle, the light ahead and its stop line), which the scripted driver's throttle reads.
route: {enabled: true, path_line: centre}  # as its runs had (before 2026-12-24)
observation: {latent_extras: [command, route_points, route_path, route_path_near, affordances]}
