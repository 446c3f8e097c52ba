# The privileged diagnostic of distillation, third arm (scripts/privileged_student.sh
# near): the second arm's inputs (studies/privileged_student_path.yml) with the lane centre
# line also 1-20 m ahead at eight points (route_path_near), where the scripted driver's
# pure pursuit looks (2-10 m).
route: {enabled: true, path_line: centre}  # as its runs had (before 2026-12-24)
observation: {latent_extras: [command, route_points, route_path, route_path_near]}
