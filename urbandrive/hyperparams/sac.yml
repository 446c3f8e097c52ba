# SAC with the paper's settings (../shared/PAPER.md), keyed by observation mode.
# Values are read with yaml.safe_load; `train.py agent --hyperparams key=value` overrides.
latent:
  policy: MlpPolicy
  learning_rate: 3.0e-4
  buffer_size: 30000
  batch_size: 64
  gamma: 0.99
  train_freq: [1, episode]   # optimise between episodes...
  gradient_steps: 600        # ...600 steps each time
  learning_starts: 100
camera:
  policy: CnnPolicy
  learning_rate: 3.0e-4
  buffer_size: 30000
  batch_size: 64
  gamma: 0.99
  train_freq: [1, episode]
  gradient_steps: 600
  learning_starts: 100
  optimize_memory_usage: false
  policy_kwargs:
    features_extractor: paper_cnn
