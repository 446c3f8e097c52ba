# A camera student distilled from the scripted driver, on the frozen 64-town VAE
# (urbandrive/pretrained/generalist/vae.pt): the latent of the front camera, the speed,
# and the route as a camera agent may see it (the next junction's command and the next
# three junction exits, each with 2 m of noise), no privileged input. The same DAgger
# loop and evaluation as the privileged students (scripts/privileged_student.sh, with
# OBS=latent CONFIG=studies/student_latent.yml).
route: {enabled: true, point_noise: 2.0}
observation: {latent_extras: [speed, command, route_points]}
