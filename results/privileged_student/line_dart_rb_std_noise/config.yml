algo: sac
obs: kinematics
seed: 0
profile: sb3
budget:
  episodes: 0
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
    features_extractor: standardise
env:
  route:
    enabled: true
    path_line: driving
  observation:
    latent_extras:
    - command
    - route_points
    - route_path
    - route_path_near
    - affordances
    type: kinematics
  net: procedural_0-63
imitation:
  iterations: 6
  steps: 20000
  steer_noise: 0.1
  input_noise: 0.3
