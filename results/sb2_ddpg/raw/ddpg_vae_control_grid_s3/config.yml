algo: ddpg
obs: latent
seed: 3
profile: sb3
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
env:
  observation:
    latent_extras:
    - speed
    - action
    type: latent
    vae: /work/exp/runs/study_sb2_ddpg/vae.pt
  net: grid
vae_sha256: 67640879c6b4e83ace1c3ead0de2344583cd3dcb2e7626d59dadf9b70dd411aa
