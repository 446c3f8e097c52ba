# The paper's comparison on SUMO towns (issue 7):
#   python train.py study --config studies/paper.yml
# Resumable: run the same command again after an interruption, in this session or a
# later one. Finished runs are archived in results/paper/raw/ (commit it); the
# report there is rebuilt from those files alone (--report).
out: runs/study_paper
results: results/paper
frames: 10000          # 5,000 per training town, for one VAE shared by all latent agents
vae_time_limit: 600    # [s]
episodes: 100          # the paper's budget
eval_episodes: 20
eval_nets: [arterial, organic]   # towns no agent or VAE saw: the generalisation matrix
jobs: 2                # two runs at once, one torch thread each
# Latent agents also see their speed and last action (see README "Pipeline": with the
# latent alone SAC reached 0 % success). The pixel baseline sees the camera frame only,
# as in the paper.
env:
  observation:
    latent_extras: [speed, action]
baseline: ddpg_pixels
agents:
  ddpg_pixels: {algo: ddpg, obs: camera}
  ddpg_vae: {algo: ddpg, obs: latent}
  ppo_vae: {algo: ppo, obs: latent}
  sac_vae: {algo: sac, obs: latent}
  # the paper's second claim: the same SAC, with a VAE trained from scratch between
  # episodes on the agent's own frames instead of pre-trained and frozen
  sac_vae_online: {algo: sac, obs: latent, online_vae: scratch}
runs:
  - {towns: [grid], agents: [ddpg_pixels, ddpg_vae, ppo_vae, sac_vae], seeds: [0, 1, 2]}
  - {towns: [curvy], agents: [ddpg_vae, ppo_vae, sac_vae], seeds: [0, 1, 2]}
  - {towns: [grid], agents: [sac_vae_online], seeds: [0, 1, 2]}
