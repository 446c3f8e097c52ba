algo: sac
obs: latent
seed: 1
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
    vae: /work/main/runs/study_generalist/vae.pt
  net:
    procedural:
      seeds:
      - 0
      - 15
vae_sha256: f281a05b8b4fd1ca9a8bbc749a3904eac97c280693f50493f11d867b51c33f10
