algo: sac
obs: latent
seed: 2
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
    vae: /work/main/runs/town_encoder/town.pt
  net:
    procedural:
      seeds:
      - 0
      - 63
vae_sha256: aedc634bcbfbc721d02610989e8a10bf833da646cc4ac55b815d30967ab86759
