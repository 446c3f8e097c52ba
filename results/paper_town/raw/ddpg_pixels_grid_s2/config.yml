algo: ddpg
obs: camera
seed: 2
budget:
  episodes: 100
  steps: null
n_envs: 1
checkpoint_every: 10
hyperparams:
  policy: CnnPolicy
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
  policy_kwargs:
    features_extractor: paper_cnn
env:
  observation:
    latent_extras:
    - speed
    - action
    type: camera
  net: grid
