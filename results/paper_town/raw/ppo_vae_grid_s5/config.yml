algo: ppo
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
  n_steps: 256
  batch_size: 64
  learning_rate: 0.003
  n_epochs: 10
  ent_coef: 0.0
  gamma: 0.99
env:
  observation:
    latent_extras:
    - speed
    - action
    type: latent
    vae: /work/main/runs/town_encoder/town.pt
  net: grid
vae_sha256: aedc634bcbfbc721d02610989e8a10bf833da646cc4ac55b815d30967ab86759
