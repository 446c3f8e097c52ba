# The pipeline (`python train.py`, the same as `train.py pipeline`): frames -> VAE -> SAC on
# the latent -> evaluation, on one town. Every key is the default of the `train.py
# pipeline` option of the same name (urbandrive/pipeline.py reads this file); docs/agents.md
# says why each value is what it is.
net: grid
frames: 10000          # camera frames of the noisy scripted driver, for the VAE
seed: 0
data_dir: data         # where the frames go
model_dir: models      # where the VAE goes
run_dir: runs          # where the agent's run goes
vae:                   # VAETrainConfig (urbandrive/vae/train.py) over its defaults
  lr: 1.0e-3           # ten times the paper's
  warmup: 100          # [batches]
  epochs: 15
  stop_recon_r2: 0.8   # stop on the reconstruction and the latent probe, not on wall
  stop_probe_r2: 0.8   # time: a seed gives the same VAE on any machine
  time_limit: null     # [s]
  traffic_weight: 0.0
episodes: null         # a fixed SAC budget in episodes (no stop on competence)
max_episodes: 100      # the SAC budget when it stops on competence
stop_at_success: 1.0   # stop at the first snapshot that succeeds this often
competence_episodes: 10
checkpoint_every: 10   # [episodes]
eval_episodes: 20
eval_seed: 1000        # episode seeds eval_seed .. eval_seed + eval_episodes - 1
backend: sb3
demonstrations: 0      # [steps] of the scripted driver in the replay buffer before learning
# SAC over urbandrive/hyperparams/sac.yml: 300 gradient steps after every episode, not 600
sac_hyperparams: [gradient_steps=300]
# and on the sb3 backend PyTorch's fused Adam (the same update in fewer ops)
sb3_hyperparams: ["policy_kwargs={optimizer_kwargs: {fused: true}}"]
env:                   # env overrides of every step
  observation:
    latent_extras: [speed, action]  # the agent's speed and last action beside the latent:
    #                                 a single frame does not show the speed
