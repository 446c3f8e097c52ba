# The best trial (83fe5180) of the sweep sweeps/ddpg_vae_grid.yml: return_mean10 695.5 after 100 episodes.
# Use it with: python train.py agent --profile docs/results/sweep_ddpg_vae_grid/best.yml
ddpg:
  policy: sb2_ddpg
  tau: 0.0015569431402912292
  learning_starts: 0
  action_noise:
    type: ornstein_uhlenbeck
    theta: 5.884144688663319
    sigma: 0.816157606110799
  policy_kwargs:
    net_arch:
    - 64
    - 64
    output_init: 0.003
    critic_action_layer: 1
  learning_rate: 0.0013125203138547848
  actor_learning_rate: 0.0006249238960772409
