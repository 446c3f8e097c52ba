algo: ppo
obs: latent
seed: 0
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
    vae: /work/main/runs/study_paper/vae.pt
  net: curvy
vae_sha256: bcaf90154d6d4ad660773e04510a3f9eabc17a8d9562c302a1b786640177d90f
