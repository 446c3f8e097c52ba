algo: sac
obs: latent
seed: 1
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
env:
  observation:
    latent_extras:
    - speed
    - action
    type: latent
    vae: /work/main/runs/study_paper/vae.pt
  net: curvy
vae_sha256: bcaf90154d6d4ad660773e04510a3f9eabc17a8d9562c302a1b786640177d90f
