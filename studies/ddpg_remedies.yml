# Why DDPG + VAE does not learn on grid in the paper study, and three remedies (issue 7):
#   python train.py study --config studies/ddpg_remedies.yml
# The paper study's DDPG actors steer at full lock on almost every step
# (results/paper/experiments/action_saturation.json, from
# python scripts/action_saturation.py). Three suspects, one change each:
#   - the speed input is in m/s (0-14) beside latent means of about 0.5 and actions in
#     [-1, 1]: ddpg_vae_speed_fraction sees it as a fraction of the top speed instead;
#   - the paper's 300 gradient steps after every episode are ~15 updates per transition
#     while early episodes last ~20 steps: ddpg_vae_utd1 makes one update per env step;
#   - SB3's DDPG trains the actor at the critic's learning rate (1e-3), where the
#     original Stable Baselines DDPG the paper used has 1e-4 for the actor:
#     ddpg_vae_actor_lr sets that.
# Everything else is the paper study's: same VAE and settings, so out is shared with it
# (its ddpg_vae runs are reused, not trained again, when they are there). Those were
# trained before the renderer changes of 2026-12-14 (far field from a half-resolution raster),
# so ddpg_vae_control trains the unchanged agent again on today's code beside the
# remedies: the comparison that isolates them.
out: runs/study_paper
results: results/ddpg_remedies
frames: 10000
vae_time_limit: 600    # [s]
episodes: 100
eval_episodes: 20
eval_nets: [arterial, organic]
jobs: 2
env:
  observation:
    latent_extras: [speed, action]
baseline: ddpg_vae
agents:
  ddpg_vae: {algo: ddpg, obs: latent}
  ddpg_vae_control: {algo: ddpg, obs: latent}
  ddpg_vae_speed_fraction:
    algo: ddpg
    obs: latent
    env: {observation: {latent_extras: [speed_fraction, action]}}
  ddpg_vae_utd1: {algo: ddpg, obs: latent, hyperparams: [gradient_steps=-1]}
  ddpg_vae_actor_lr: {algo: ddpg, obs: latent, hyperparams: [actor_learning_rate=0.0001]}
runs:
  - {towns: [grid], agents: [ddpg_vae, ddpg_vae_control, ddpg_vae_speed_fraction,
                             ddpg_vae_utd1, ddpg_vae_actor_lr], seeds: [0, 1, 2]}
  # the one arm with a learning seed, and its control, get three more seeds
  - {towns: [grid], agents: [ddpg_vae_control, ddpg_vae_actor_lr], seeds: [3, 4, 5]}
