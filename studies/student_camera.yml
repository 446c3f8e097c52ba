# A camera student distilled from the scripted driver, end to end: the paper's CNN on the
# front camera frame, trained by DAgger with the speed and the route as a camera agent
# may see it (the next junction's command and the next three junction exits, each with
# 2 m of noise) beside its features; no privileged input. Run with
# OBS=camera CONFIG=studies/student_camera.yml bash scripts/privileged_student.sh camera RUN
# (the same loop and evaluation as the privileged students).
route: {enabled: true, point_noise: 2.0}
observation: {latent_extras: [speed, command, route_points]}
