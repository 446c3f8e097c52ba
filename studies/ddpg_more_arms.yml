# DDPG + VAE past issue 17's list: each arm is one change over its best arm so far,
# sb2 + Ornstein-Uhlenbeck noise with a 1 s correlation time (3 of 6 seeds at 80 %
# in results/ddpg_sb2_arms). The list itself is done: gauss, ou_1s, steer_limit,
# steer_penalty and step_005 were run there; gSDE does not exist for DDPG in SB3.
#   python train.py study --config studies/ddpg_more_arms.yml        (resumable)
# Fixed before any of its runs trained:
# - the VAE, frames, budget and evaluation are studies/paper_profiles.yml's (out is
#   shared, so its fixed-epoch VAE runs/study_paper_profiles/vae.pt is reused): 100
#   episodes, 20 evaluation episodes on grid and on the held-out arterial and organic;
# - seeds 0-5 for every arm, and the arms' control (ou_1s itself) on this VAE, since
#   which seeds learn depends on the VAE (docs/study.md);
# - the target: >= 80 % evaluation success on grid in >= 5 of 6 seeds.
# The arms:
#   ou_1s:           the control, sb2 + OU theta 10, sigma 0.87, dt 0.01 (1 s, spread 0.2);
#   ou_1s_warmup:    + 1,000 steps of uniform random actions before learning
#                    (learning_starts 1000 instead of the sb2 profile's 0; rl-zoo's DDPG and TD3 use
#                    10,000, which would spend most of the 100 episodes);
#   ou_1s_no_action: + the paper's state without the last action as an input (latent
#                    and speed only): an actor that sees its own last steering can hold
#                    a full lock it once took, and half the failed runs end locked.
#   ou_1s_twin_q:    + two critics and the smaller of their targets (TD3's clipped double
#                    Q; SB3's DDPG is TD3 with one critic): against the critic's
#                    overestimation that can drive the actor to a full lock. Added after
#                    the first two control runs were archived (5 % and 100 % on grid),
#                    before any run of it; its policy_kwargs spell out the sb2
#                    profile's as well as n_critics (an override merges into them).
out: runs/study_paper_profiles
results: results/ddpg_more_arms
frames: 10000
vae_options: {epochs: 26}
episodes: 100
eval_episodes: 20
eval_nets: [arterial, organic]
jobs: 2
env:
  observation:
    latent_extras: [speed, action]
baseline: ddpg_vae_sb2_ou_1s
agents:
  ddpg_vae_sb2_ou_1s:
    algo: ddpg
    obs: latent
    profile: sb2
    hyperparams: ["action_noise={type: ornstein_uhlenbeck, theta: 10.0, sigma: 0.87, dt: 0.01}"]
  ddpg_vae_sb2_ou_1s_warmup:
    algo: ddpg
    obs: latent
    profile: sb2
    hyperparams: ["action_noise={type: ornstein_uhlenbeck, theta: 10.0, sigma: 0.87, dt: 0.01}",
                  "learning_starts=1000"]
  ddpg_vae_sb2_ou_1s_no_action:
    algo: ddpg
    obs: latent
    profile: sb2
    hyperparams: ["action_noise={type: ornstein_uhlenbeck, theta: 10.0, sigma: 0.87, dt: 0.01}"]
    env: {observation: {latent_extras: [speed]}}
  ddpg_vae_sb2_ou_1s_twin_q:
    algo: ddpg
    obs: latent
    profile: sb2
    hyperparams: ["action_noise={type: ornstein_uhlenbeck, theta: 10.0, sigma: 0.87, dt: 0.01}",
                  "policy_kwargs={net_arch: [64, 64], output_init: 3.0e-3, critic_action_layer: 1, n_critics: 2}"]
runs:
  - {towns: [grid], agents: [ddpg_vae_sb2_ou_1s, ddpg_vae_sb2_ou_1s_warmup,
                             ddpg_vae_sb2_ou_1s_no_action, ddpg_vae_sb2_ou_1s_twin_q],
     seeds: [0, 1, 2, 3, 4, 5]}
