# DDPG + VAE on grid: a sweep of its exploration and network settings over the sb2
# profile (issue 17's DDPG), to feed the DDPG arms study.
#   python train.py tune --config sweeps/ddpg_vae_grid.yml      (resumable)
# Fixed before looking at any result: 30 trials of at most 100 episodes (the paper's
# budget), ASHA on the mean training return of the last 10 episodes with rungs at 20 and
# 60 episodes, Optuna TPE seeded 0. Every trial trains with seed 100, a seed that none of
# the study's runs (seeds 0-5) use, so the best settings are then judged on the study's
# six seeds, not on the seed they were picked on. Only grid, the training town, is used.
# The VAE is the one of studies/sb2_ddpg.yml (sha256 in results/sb2_ddpg/vae/):
# python train.py study --config studies/sb2_ddpg.yml makes it.
out: runs/sweep_ddpg_vae_grid
results: results/sweep_ddpg_vae_grid
agent: {algo: ddpg, obs: latent, profile: sb2}
net: grid
vae: runs/study_sb2_ddpg/vae.pt
env:
  observation:
    latent_extras: [speed, action]
episodes: 100
n_trials: 30
seed: 100
max_concurrent: 2
grace_period: 20
reduction_factor: 3
space:
  # exploration: Ornstein-Uhlenbeck at SB3's dt 0.01; theta 0.15 is SB3's (a correlation
  # time of ~667 steps), theta 10 the 1 s of the best arm so far
  hyperparams.action_noise.theta: {type: loguniform, low: 0.15, high: 30.0}
  hyperparams.action_noise.sigma: {type: loguniform, low: 0.05, high: 1.0}
  # networks and their learning rates
  hyperparams.policy_kwargs.net_arch: {type: choice, values: [[64, 64], [256, 256], [400, 300]]}
  hyperparams.learning_rate: {type: loguniform, low: 1.0e-4, high: 3.0e-3}
  hyperparams.actor_learning_rate: {type: loguniform, low: 1.0e-5, high: 1.0e-3}
  hyperparams.tau: {type: loguniform, low: 1.0e-3, high: 2.0e-2}
