# The paper's study on the town encoder (issue 39, item 4): a third column beside the
# sb3 and sb2 ones of studies/paper_profiles.yml.
#   bash studies/town_encoder.sh                           # builds runs/town_encoder/town.pt
#   python train.py study --config studies/paper_town.yml  # resumable, across sessions
# Fixed before any of its runs trained: everything is studies/paper_profiles.yml's sb3
# column (SB3's defaults, the paper's hyperparameters, 100 episodes, 20 evaluation
# episodes, held-out arterial and organic, latent extras speed and action), except the
# VAE: the town encoder (the paper's four convolutions and 64-d latent, trained on 200
# procedural towns and two real cities with the semantic classes, depth and affordances
# as targets; docs/generalist.md#the-town-encoder), used as it is and frozen. grid and
# curvy are bundled towns it never saw. DDPG and PPO get 6 seeds on grid, for the issue's
# targets (DDPG + VAE >= 80 % in >= 5 of 6, PPO + VAE >= 80 % in >= 4 of 6); the rest 3.
# The pixel baseline is not trained again: its runs are studies/paper.yml's (the pixel
# agent does not see the VAE), copied by the runner after it checks their config.
out: runs/study_paper_town
results: results/paper_town
vae: runs/town_encoder/town.pt
episodes: 100
eval_episodes: 20
eval_nets: [arterial, organic]
jobs: 1
env:
  observation:
    latent_extras: [speed, action]
baseline: ddpg_pixels
reuse:
  ddpg_pixels: {study: studies/paper.yml, accept_metrics_versions: [3]}
agents:
  ddpg_pixels: {algo: ddpg, obs: camera}
  ddpg_vae: {algo: ddpg, obs: latent}
  ppo_vae: {algo: ppo, obs: latent}
  sac_vae: {algo: sac, obs: latent}
runs:
  - {towns: [grid], agents: [ddpg_pixels], seeds: [0, 1, 2]}
  - {towns: [grid], agents: [ddpg_vae, ppo_vae], seeds: [0, 1, 2, 3, 4, 5]}
  - {towns: [grid], agents: [sac_vae], seeds: [0, 1, 2]}
  - {towns: [curvy], agents: [ddpg_vae, ppo_vae, sac_vae], seeds: [0, 1, 2]}
