algo: sac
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
  learning_rate: 0.0003
  buffer_size: 30000
  batch_size: 64
  gamma: 0.99
  train_freq:
  - 1
  - episode
  gradient_steps: 600
  learning_starts: 100
  policy_kwargs:
    optimizer_kwargs:
      fused: true
env:
  observation:
    latent_extras:
    - speed
    - action
    type: latent
    vae: /work/main/runs/traffic/models/vae_grid.pt
  net: grid
demonstrations:
  steps: 5000
vae_sha256: 41962b3fb6eaa4b0aaeaea9fadbd44566fff8721f6370ac3716d603fd8d47244
competence:
  threshold: 1.0
  episodes: 10
  every: 5
  start_after: 10
  seed: 2000
