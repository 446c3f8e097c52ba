algo: ddpg
obs: latent
seed: 3
profile: sb2
budget:
  episodes: 100
  steps: null
n_envs: 1
checkpoint_every: 10
hyperparams:
  policy: sb2_ddpg
  buffer_size: 10000
  batch_size: 64
  gamma: 0.99
  tau: 0.005
  train_freq:
  - 1
  - episode
  gradient_steps: 300
  learning_starts: 0
  action_noise:
    type: ornstein_uhlenbeck
    theta: 0.15
    sigma: 0.2
  policy_kwargs:
    net_arch:
    - 64
    - 64
    output_init: 0.003
    critic_action_layer: 1
  learning_rate: 0.001
  actor_learning_rate: 0.0001
env:
  observation:
    latent_extras:
    - speed
    - action
    type: latent
    vae: /work/exp/runs/study_sb2_ddpg/vae.pt
  net: grid
vae_sha256: 67640879c6b4e83ace1c3ead0de2344583cd3dcb2e7626d59dadf9b70dd411aa
