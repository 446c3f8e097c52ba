# The paper's reference figures, which the study report prints beside its own (the
# "paper x" column of table.md, "paper_multiple" in summary.json): each agent's mean
# return as a multiple of the pixel DDPG baseline's, by algorithm and observation.
# Only a study whose baseline is the pixel DDPG (ddpg on camera) is compared with them.
multiples:
  ddpg:
    latent: 2.15
  ppo:
    latent: 2.15
  sac:
    latent: 4.92
