algo: ppo
obs: latent
seed: 0
profile: sb3
budget:
  episodes: 500
  steps: null
n_envs: 1
checkpoint_every: 10
hyperparams:
  policy: MlpPolicy
  n_steps: 256
  batch_size: 64
  learning_rate: 0.0003
  n_epochs: 10
  ent_coef: 0.0
  gamma: 0.99
env:
  observation:
    latent_extras:
    - speed
    - action
    type: latent
    vae: /work/exp/runs/study_sb2_ddpg/vae.pt
  net: grid
vae_sha256: 67640879c6b4e83ace1c3ead0de2344583cd3dcb2e7626d59dadf9b70dd411aa
