# DDPG + VAE with the original Stable Baselines' defaults (issue 17):
#   python train.py study --config studies/sb2_ddpg.yml
# The paper study's settings for DDPG + VAE on grid (100 episodes, 20 evaluation
# episodes on grid, arterial and organic, speed and last action beside the latent), with
# the sb2 hyperparameter profile (urbandrive/hyperparams/profiles/sb2.yml: 64-64
# networks, output layers uniform in +-3e-3, the action joining the critic after its
# first layer, actor 1e-4 and critic 1e-3, no random warm-up). Its VAE is trained anew
# on grid's frames, so ddpg_vae_control trains the paper study's SB3-default DDPG on the
# same VAE beside it: the comparison that isolates the profile.
# Resumable: run the same command again after an interruption.
out: runs/study_sb2_ddpg
results: results/sb2_ddpg
frames: 10000
vae_time_limit: 600    # [s]
episodes: 100
eval_episodes: 20
eval_nets: [arterial, organic]
jobs: 2
env:
  observation:
    latent_extras: [speed, action]
baseline: ddpg_vae_control
agents:
  ddpg_vae_sb2: {algo: ddpg, obs: latent, profile: sb2}
  ddpg_vae_control: {algo: ddpg, obs: latent}
runs:
  - {towns: [grid], agents: [ddpg_vae_sb2, ddpg_vae_control], seeds: [0, 1, 2, 3, 4, 5]}
