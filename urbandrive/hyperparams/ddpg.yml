# DDPG with the paper's settings (../shared/PAPER.md), keyed by observation mode.
# The paper's "gradient clipping 0.005" is read as the soft-update tau.
latent:
  policy: MlpPolicy
  buffer_size: 10000
  batch_size: 64
  gamma: 0.99
  tau: 0.005
  train_freq: [1, episode]
  gradient_steps: 300
  learning_starts: 100
  action_noise: {type: ornstein_uhlenbeck, theta: 0.15, sigma: 0.2}
camera:                      # the raw-pixel baseline
  policy: CnnPolicy
  buffer_size: 10000
  batch_size: 64
  gamma: 0.99
  tau: 0.005
  train_freq: [1, episode]
  gradient_steps: 300
  learning_starts: 100
  action_noise: {type: ornstein_uhlenbeck, theta: 0.15, sigma: 0.2}
  policy_kwargs:
    features_extractor: paper_cnn
