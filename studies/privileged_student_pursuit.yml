# The privileged diagnostic of distillation, fifth arm (scripts/privileged_student.sh
# pursuit): the fourth arm's inputs (studies/privileged_student_afford.yml) and the
# route's point where the scripted driver's pure pursuit aims at the ego's speed
# (route_pursuit), added after the fourth arm's failures showed the student turning
# into a junction's turn while the road before it still bends the other way.
route: {enabled: true, path_line: centre}  # as its runs had (before 2026-12-24)
observation: {latent_extras: [command, route_points, route_path, route_path_near, route_pursuit, affordances]}
