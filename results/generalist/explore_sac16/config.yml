algo: sac
obs: latent
seed: 0
profile: sb3
budget:
  episodes: 300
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
env:
  observation:
    latent_extras:
    - speed
    - action
    type: latent
    vae: /work/main/runs/gen/vae.pt
  net:
    procedural:
      seeds:
      - 0
      - 15
vae_sha256: d9fde05e3575f6dcc5efc1efccb95d99efc1e18e6ac7dbc7794c3f8f89e4f61b
