algo: ppo
obs: latent
seed: 2
profile: sb2
budget:
  episodes: 100
  steps: null
n_envs: 1
checkpoint_every: 10
hyperparams:
  policy: MlpPolicy
  n_steps: 256
  batch_size: 64
  learning_rate: 0.003
  n_epochs: 10
  ent_coef: 0.0
  gamma: 0.99
env:
  observation:
    latent_extras:
    - speed
    - action
    type: latent
    vae: /work/main/runs/study_paper_profiles/vae.pt
  net: curvy
vae_sha256: f573dd0a363dbcc37fa4f75377379392ab3ae94040f9c68904e11f338aa83a29
