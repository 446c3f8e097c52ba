# A camera student that keeps the privileged student's policy and learns to perceive its
# inputs (urbandrive/agents/perception.py): the front camera frame, with the speed, the
# last action and the route as a camera agent may see it (the next junction's command
# and the next three junction exits, each with 2 m of noise). The route path is the
# scripted driver's driving line, as the privileged student's. Camera randomisation
# (tint, brightness, contrast, sensor noise, pitch and height jitter, drawn per episode)
# is the augmentation. Run with
# OBS=camera CONFIG=studies/student_perceive.yml bash scripts/privileged_student.sh \
#     perceive RUN --imitate-noise 0.1 --imitate-policy runs/privileged_student_line_dart_rb_std
route: {enabled: true, path_line: driving, point_noise: 2.0}
observation:
  latent_extras: [speed, action, command, route_points]
  randomize: {enabled: true}
