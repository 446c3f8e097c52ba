# DDPG + VAE down the list of issue 17, one change each over the sb2 profile:
#   python train.py study --config studies/ddpg_sb2_arms.yml [--agents ARM]
# Run the arms in this order and stop at the first that learns (>= 80 % evaluation
# success on grid in >= 5 of 6 seeds). Everything else is studies/sb2_ddpg.yml's, on its
# VAE (out is shared, so runs/study_sb2_ddpg/vae.pt is reused), whose ddpg_vae_sb2 runs
# are the arms' baseline.
#   gauss: Gaussian action noise, sigma 0.1, instead of Ornstein-Uhlenbeck;
#   ou_1s: Ornstein-Uhlenbeck with a correlation time of 10 steps (1 s): theta 10 at SB3's
#          dt 0.01 (SB3's theta 0.15 is ~667 steps, close to a random walk), sigma 0.87 for
#          a stationary standard deviation of 0.2.
#   steer_limit: the steering command moves at most 0.15 per step (ego.max_steer_change,
#          learning-to-drive-in-5-minutes' MAX_STEERING_DIFF);
#   steer_penalty: a reward term of -0.1 x steer^2 per step (reward.weights.steer);
#   step_005: 0.05 s control steps (sim.step_length), 2,000 steps per episode (100 s).
# Not run: gSDE, which SB3 offers for SAC, PPO and A2C only, not for DDPG.
out: runs/study_sb2_ddpg
results: results/ddpg_sb2_arms
frames: 10000
vae_time_limit: 600    # [s]
episodes: 100
eval_episodes: 20
eval_nets: [arterial, organic]
jobs: 2
env:
  observation:
    latent_extras: [speed, action]
baseline: ddpg_vae_sb2
agents:
  ddpg_vae_sb2: {algo: ddpg, obs: latent, profile: sb2}
  ddpg_vae_sb2_gauss:
    algo: ddpg
    obs: latent
    profile: sb2
    hyperparams: ["action_noise={type: normal, sigma: 0.1}"]
  ddpg_vae_sb2_ou_1s:
    algo: ddpg
    obs: latent
    profile: sb2
    hyperparams: ["action_noise={type: ornstein_uhlenbeck, theta: 10.0, sigma: 0.87, dt: 0.01}"]
  ddpg_vae_sb2_steer_limit:
    algo: ddpg
    obs: latent
    profile: sb2
    env: {ego: {max_steer_change: 0.15}}
  ddpg_vae_sb2_steer_penalty:
    algo: ddpg
    obs: latent
    profile: sb2
    env: {reward: {weights: {steer: -0.1}}}
  ddpg_vae_sb2_step_005:
    algo: ddpg
    obs: latent
    profile: sb2
    env: {sim: {step_length: 0.05}, termination: {max_episode_steps: 2000}}
  # the best trial of sweeps/ddpg_vae_grid.yml (30 trials on seed 100), judged on the
  # study's six seeds: OU theta 5.9 sigma 0.82, critic 1.3e-3, actor 6.2e-4, tau 0.0016
  ddpg_vae_swept:
    algo: ddpg
    obs: latent
    profile: results/sweep_ddpg_vae_grid/best.yml
runs:
  - {towns: [grid], seeds: [0, 1, 2, 3, 4, 5], agents: [ddpg_vae_sb2_gauss, ddpg_vae_sb2_ou_1s,
     ddpg_vae_sb2_steer_limit, ddpg_vae_sb2_steer_penalty, ddpg_vae_sb2_step_005,
     ddpg_vae_swept]}
