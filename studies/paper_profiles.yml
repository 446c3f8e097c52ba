# The paper study again, two columns side by side (issue 17, item 4): every agent of
# studies/paper.yml with SB3's defaults (profile sb3) and with the original Stable
# Baselines' defaults rebuilt on SB3 (profile sb2, docs/agents.md#profiles), on one VAE.
#   python train.py study --config studies/paper_profiles.yml        (resumable)
# Fixed before any of its runs trained: everything is studies/paper.yml's (frames, the
# paper's VAE learning rate, 100 episodes, 20 evaluation episodes, held-out arterial and
# organic, seeds 0-2), except the VAE's stop: 26 epochs, the number the paper study's VAE
# reached in its 600 s limit, so that this VAE does not depend on the machine's load.
# The sb3 pixel baseline is not trained again: its three runs are studies/paper.yml's, whose
# config.yml and evaluation are this study's (the pixel agent does not see the VAE, the one
# input that differs), copied by the runner after it checks that (reuse, below;
# urbandrive/study/reuse.py). They were trained with urbandrive 0.1.0 and evaluated with
# metrics version 3, accepted here: version 4 only adds arrivals at dead-end lanes, and the
# bundled towns have none (tests/netbuild/test_nets.py). That saves about
# 18 core-hours: a pixel run costs about 6 on this machine (results/bench/cnn_layouts.json).
# The runner starts the longest runs first, the sb2 pixel baseline; to get the latent
# agents' columns first, name them:
#   python train.py study --config studies/paper_profiles.yml \
#       --agents ddpg_vae ddpg_vae_sb2 ppo_vae ppo_vae_sb2 sac_vae sac_vae_sb2
# The online-VAE ablation is not repeated (it does not depend on the profile question).
out: runs/study_paper_profiles
results: results/paper_profiles
frames: 10000
vae_options: {epochs: 26}
episodes: 100
eval_episodes: 20
eval_nets: [arterial, organic]
jobs: 2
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
  ddpg_pixels_sb2: {algo: ddpg, obs: camera, profile: sb2}
  ddpg_vae_sb2: {algo: ddpg, obs: latent, profile: sb2}
  ppo_vae_sb2: {algo: ppo, obs: latent, profile: sb2}
  sac_vae_sb2: {algo: sac, obs: latent, profile: sb2}
runs:
  - {towns: [grid], agents: [ddpg_vae, ddpg_vae_sb2, ppo_vae, ppo_vae_sb2, sac_vae, sac_vae_sb2],
     seeds: [0, 1, 2]}
  - {towns: [curvy], agents: [ddpg_vae, ddpg_vae_sb2, ppo_vae, ppo_vae_sb2, sac_vae, sac_vae_sb2],
     seeds: [0, 1, 2]}
  - {towns: [grid], agents: [ddpg_pixels, ddpg_pixels_sb2], seeds: [0, 1, 2]}
