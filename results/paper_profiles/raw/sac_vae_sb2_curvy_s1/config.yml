algo: sac
obs: latent
seed: 1
profile: sb2
budget:
  episodes: 100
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
    net_arch:
    - 64
    - 64
env:
  observation:
    latent_extras:
    - speed
    - action
    type: latent
    vae: /work/main/runs/study_paper_profiles/vae.pt
  net: curvy
vae_sha256: f573dd0a363dbcc37fa4f75377379392ab3ae94040f9c68904e11f338aa83a29
