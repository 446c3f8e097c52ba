# The privileged diagnostic of distillation, second arm (scripts/privileged_student.sh
# path): the first arm's inputs (studies/privileged_student_route.yml) and the route's
# lane centre line 4-26 m ahead in the ego frame (route_path), the geometry the scripted
# driver steers by.
route: {enabled: true, path_line: centre}  # as its runs had (before 2026-12-24)
observation: {latent_extras: [command, route_points, route_path]}
