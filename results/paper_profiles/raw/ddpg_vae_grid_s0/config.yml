algo: ddpg
obs: latent
seed: 0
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
    vae: /work/main/runs/study_paper_profiles/vae.pt
  net: grid
vae_sha256: f573dd0a363dbcc37fa4f75377379392ab3ae94040f9c68904e11f338aa83a29
