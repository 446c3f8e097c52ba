algo: ddpg
obs: latent
seed: 5
profile: sb3
budget:
  episodes: 100
  steps: null
n_envs: 1
checkpoint_every: 10
hyperparams:
  policy: MlpPolicy
  buffer_size: 10000
  batch_size: 64
  gamma: 0.99
  tau: 0.005
  train_freq:
  - 1
  - episode
  gradient_steps: 300
  learning_starts: 100
  action_noise:
    type: ornstein_uhlenbeck
    theta: 0.15
    sigma: 0.2
env:
  observation:
    latent_extras:
    - speed
    - action
    type: latent
    vae: /work/main/runs/town_encoder/town.pt
  net: grid
vae_sha256: aedc634bcbfbc721d02610989e8a10bf833da646cc4ac55b815d30967ab86759
