algo: sac
obs: camera
seed: 0
profile: sb3
budget:
  episodes: 0
  steps: null
n_envs: 1
checkpoint_every: 10
hyperparams:
  policy: CnnPolicy
  learning_rate: 0.0003
  buffer_size: 30000
  batch_size: 64
  gamma: 0.99
  train_freq:
  - 1
  - episode
  gradient_steps: 600
  learning_starts: 100
  optimize_memory_usage: false
  policy_kwargs:
    features_extractor: perceive
    features_extractor_kwargs:
      visible:
      - speed
      - action
      - command
      - route_points
      privileged:
      - command
      - route_points
      - route_path
      - route_path_near
      - affordances
      route_points: 3
env:
  route:
    enabled: true
    path_line: driving
    point_noise: 2.0
  observation:
    latent_extras:
    - speed
    - action
    - command
    - route_points
    randomize:
      enabled: true
    type: camera
  net:
  - procedural_2000-2063
  - wildau
  - bad_hersfeld
imitation:
  iterations: 4
  steps: 20000
  steer_noise: 0.1
  epochs: 3
  episode_steps: 200
  policy_from: /work/main/runs/privileged_student_line_dart_rb_std_noise/final.zip
  action_weight: 10.0
  policy_sha256: dea7e358f7e856cbc3d55b6ebb0bc4759172a74e61e111e49bc2ca98a74dadb3
  privileged:
  - command
  - route_points
  - route_path
  - route_path_near
  - affordances
