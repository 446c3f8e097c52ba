# The privileged diagnostic of distillation (scripts/privileged_student.sh): the student
# sees the kinematics (the lane pose, its speed, the curvature ahead) and the route (the
# next junction's command and the next three junction exits), no camera.
route: {enabled: true}
observation: {latent_extras: [command, route_points]}
