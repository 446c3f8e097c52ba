# Profile sb2: the original Stable Baselines (TF1) defaults, which the paper ran with,
# rebuilt on SB3 (select with `train.py agent --profile sb2`, or `profile: sb2` for a
# study agent). Keyed by algorithm; each entry goes over <algo>.yml for every
# observation mode, and policy_kwargs merge key by key. The paper's own values (in
# <algo>.yml) stay wherever it gives them: DDPG's tau 0.005, batch 64 and buffer 10,000
# stand, not SB2's 0.001, 128 and 50,000. Read from stable_baselines/{ddpg,sac}/policies.py
# and ddpg.py. Every switch is tested in tests/hyperparams/test_profiles.py.
ddpg:
  policy: sb2_ddpg             # urbandrive.agents.sb2.SB2DDPGPolicy
  policy_kwargs:
    net_arch: [64, 64]         # SB2 MlpPolicy (SB3: 400-300)
    output_init: 3.0e-3        # actor and critic output layers uniform in +-3e-3
    critic_action_layer: 1     # the action joins the critic after its first hidden layer
  learning_rate: 1.0e-3        # the critic's (SB2 critic_lr)
  actor_learning_rate: 1.0e-4  # SB2 actor_lr (SB3 trains the actor at the critic's rate)
  learning_starts: 0           # SB2 DDPG acts with its policy and noise from the first step
  #                              and trains once the buffer holds a batch (SB3: 100 random)
sac:
  policy_kwargs:
    net_arch: [64, 64]         # SB2 MlpPolicy (SB3: 256-256). SB2's SAC also learns a state
  #                              value network V with a target; SB3 uses twin target Qs.
  #                              That structure is not rebuilt.
ppo: {}
# PPO: SB2 PPO2's defaults behind the paper's values (vf_coef 0.5, max_grad_norm 0.5,
# lam 0.95, cliprange 0.2, separate 64-64 tanh networks, orthogonal init, log-std 0) are
# SB3's too, so the profile changes nothing for PPO.
