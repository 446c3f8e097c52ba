algo: ddpg
obs: latent
seed: 2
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
  actor_learning_rate: 0.0001
env:
  observation:
    latent_extras:
    - speed
    - action
    type: latent
    vae: /work/main/runs/study_paper/vae.pt
  net: grid
vae_sha256: bcaf90154d6d4ad660773e04510a3f9eabc17a8d9562c302a1b786640177d90f
