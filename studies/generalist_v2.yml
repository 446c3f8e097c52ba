# The generalist's second approach (the camera-student issue, item 3): the perceiving camera
# student distilled from the scripted driver, against the number of training towns.
#   python studies/generalist_v2.py run [--arms A ...] [--seeds S ...]   # resumable
#   python studies/generalist_v2.py report
# Fixed before any of its runs trained (2026-12-25):
# - the student: the perceiving camera student (urbandrive/agents/perception.py) with the
#   kept policy fine-tuned (`perceive_aw` of docs/generalist.md, the best camera student
#   then on the privileged students' held-out towns); the recipe below for every arm, only
#   the training towns changing. DAgger's collection episodes end after 200 steps, so that
#   its 80,000 steps visit about 400 town draws: about 64, 220 and 390 distinct towns of
#   the three pools.
# - the towns: nested procedural pools of seeds 2000 on (no other study trains, validates
#   or holds out there; the scripted driver's conformance corpus rebuilds 2000-2019),
#   with every generator feature as drawn per seed, plus the training
#   split of the real cities (wildau, bad_hersfeld; the town encoder's too), each a town
#   of the pool as any other;
# - 3 seeds per arm; the held-out groups and their evaluation are studies/generalist.yml's
#   (58 towns, evaluation seed 1000), with 10 episodes per town (that study has 20);
# - references: that study's 64-town SAC + RGB-VAE arm (its 3 seeds' archived eval.json)
#   and the scripted driver (results/generalist/references/scripted);
# - validation (choosing the run to ship): procedural_900-919 and bologna_acosta, 5 episodes.
#   The run with the highest mean validation success ships as --pretrained generalist if
#   that is above the shipped generalist's on the same towns, episodes and seed (both
#   evaluated the same way); otherwise the shipped generalist stays. The held-out towns
#   play no part in it.
out: runs/generalist_v2
results: results/generalist_v2
policy: runs/privileged_student_line_dart_rb_std  # the kept privileged policy (a run folder):
#   bash scripts/privileged_student.sh line ... (docs/generalist.md, `line_dart_rb_std`).
#   towns_1024 seed 0 kept the first build; the machine then lost runs/, and the later runs
#   keep a rebuild by the same command (2026-12-25; its DAgger losses differ in the fourth
#   digit: code changed since). Recorded here when it happened, before any of them ran.
config: studies/student_perceive.yml  # the camera student's env: the route as it may see it
train_flags: [--algo, sac, --obs, camera, --episodes, "0", --imitate, "4",
              --imitate-steps, "20000", --imitate-noise, "0.1", --imitate-epochs, "3",
              --imitate-action-weight, "10", --imitate-episode-steps, "200"]
arms:
  towns_64: [procedural_2000-2063, wildau, bad_hersfeld]
  towns_256: [procedural_2000-2255, wildau, bad_hersfeld]
  towns_1024: [procedural_2000-3023, wildau, bad_hersfeld]
  # Added after towns_1024 seed 0 was evaluated, before any run of its own (2026-12-25):
  # towns_1024's perception was far better than perceive's, yet it drove barely better,
  # so the kept policy may be what fails on perception errors. The arm is towns_64 with
  # a kept policy trained on noisy perceived inputs (imitation.input_noise 0.3, the
  # standardised units; about the median perception error of the route path points in
  # results/generalist_v2/perception/towns_1024_s0.json), built by
  #   NAME=line_dart_rb_std_noise bash scripts/privileged_student.sh line \
  #       runs/privileged_student_line_dart_rb_std_noise --imitate-noise 0.1 \
  #       --hyperparams 'policy_kwargs={features_extractor: standardise}' \
  #       --imitate-input-noise 0.3
  # Its comparison is towns_64, seed for seed.
  towns_64_noisy_policy:
    towns: [procedural_2000-2063, wildau, bad_hersfeld]
    policy: runs/privileged_student_line_dart_rb_std_noise
seeds: [0, 1, 2]
eval_episodes: 10
eval_seed: 1000
eval_groups:
  bundled: [grid, lights, curvy, arterial, organic]
  procedural: [procedural_1000-1049]
  real cities: [bologna_pasubio, berlin_doerpfeldstr, hamburg_tavf]
validation_nets: [procedural_900-919, bologna_acosta]
validation_episodes: 5
references:
  sac_rgb_vae_64: [results/generalist/raw/sac_vae_procedural_0-63_s0/eval.json,
                   results/generalist/raw/sac_vae_procedural_0-63_s1/eval.json,
                   results/generalist/raw/sac_vae_procedural_0-63_s2/eval.json]
  scripted: [results/generalist/references/scripted/eval.json]
