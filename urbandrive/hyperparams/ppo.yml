# PPO with the paper's settings (../shared/PAPER.md), keyed by observation mode.
# The original Stable Baselines' nminibatches=4 over 256 steps is batch_size 64 in SB3.
latent:
  policy: MlpPolicy
  n_steps: 256
  batch_size: 64
  learning_rate: 3.0e-3
  n_epochs: 10
  ent_coef: 0.0
  gamma: 0.99
camera:
  policy: CnnPolicy
  n_steps: 256
  batch_size: 64
  learning_rate: 3.0e-3
  n_epochs: 10
  ent_coef: 0.0
  gamma: 0.99
  policy_kwargs:
    features_extractor: paper_cnn
