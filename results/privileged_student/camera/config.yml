algo: sac
obs: camera
seed: 0
profile: sb3
budget:
  episodes: 0
  steps: null
n_envs: 1
checkpoint_every: 10
hyperparams:
  policy: CnnPolicy
  learning_rate: 0.0003
  buffer_size: 30000
  batch_size: 64
  gamma: 0.99
  train_freq:
  - 1
  - episode
  gradient_steps: 600
  learning_starts: 100
  optimize_memory_usage: false
  policy_kwargs:
    features_extractor: paper_cnn
env:
  route:
    enabled: true
    point_noise: 2.0
  observation:
    latent_extras:
    - speed
    - command
    - route_points
    type: camera
  net: procedural_0-63
imitation:
  iterations: 5
  steps: 20000
  steer_noise: 0.1
