# How many episodes PPO + VAE needs with the paper's settings (issue 17):
#   python train.py study --config studies/ppo_budget.yml
# The paper study's PPO + VAE on grid, trained for 500 episodes instead of 100, 3 seeds.
# The learning curve is the archived episodes.csv (training episodes, stochastic
# actions, with their success); the evaluation after 500 episodes is the study's.
# The sb2 profile changes nothing for PPO (urbandrive/hyperparams/profiles/sb2.yml), so
# these runs stand for both profiles. Shares studies/sb2_ddpg.yml's VAE.
out: runs/study_sb2_ddpg
results: results/ppo_budget
frames: 10000
vae_time_limit: 600    # [s]
episodes: 500
eval_episodes: 20
eval_nets: [arterial, organic]
jobs: 2
env:
  observation:
    latent_extras: [speed, action]
baseline: ppo_vae_500
agents:
  ppo_vae_500: {algo: ppo, obs: latent}
  # added after the paper's settings collapsed to standing still (see docs/study.md): the
  # same with SB3's default learning rate, 3e-4 instead of the paper's 3e-3
  ppo_vae_500_lr3e4: {algo: ppo, obs: latent, hyperparams: [learning_rate=3e-4]}
runs:
  - {towns: [grid], agents: [ppo_vae_500, ppo_vae_500_lr3e4], seeds: [0, 1, 2]}
