# The generalisation experiment (issue 16): SAC + VAE trained on 1, 4, 16 and 64
# procedural towns, 3 seeds each, the same budget for every arm; every run evaluated on
# held-out towns that no run trains on and that no configuration was picked on.
#   python train.py study --config studies/generalist.yml      (resumable; --ray for a cluster)
# Fixed before any result of it was seen:
# - training pools: procedural seeds 0, 0-3, 0-15, 0-63 (nested, so a larger pool holds
#   the smaller ones); one VAE for all arms, on 20,000 frames from the 64 towns (at most
#   15 epochs, stop at reconstruction and probe R^2 0.8, refused under reconstruction
#   R^2 0.5), so the arms differ in the policy's towns only. Its learning rate, 3e-4
#   with a 100-batch warm-up, was chosen on these frames' own validation split by
#   studies/generalist_vae_choice.sh, before any agent trained on it: the pipeline's
#   1e-3 stayed on the mean-image plateau (R^2 0.00), 1e-4 reached 0.730 and 3e-4 0.794
#   (results/generalist/vae_choice/). That script's 3e-4 VAE, trained with exactly
#   these options, was copied into the out folder rather than trained a second time;
# - budget: 300 episodes per run, from an exploratory run on 16 towns whose training
#   return rose until about episode 75, then levelled off (docs/generalist.md);
# - held out: the five bundled towns (lights added before any run of the study on
#   version-4 towns), procedural seeds 1000-1049, and three published
#   real-city nets (bologna_pasubio, berlin_doerpfeldstr, hamburg_tavf). wildau needed a
#   raster larger than one image when this set was fixed, so it is not in it;
# - validation, for any choice of configuration: procedural seeds 900-919 and
#   bologna_acosta (never in this file's evaluation). The arm and the run to ship are
#   chosen on them by train.py study --validate, 10 episodes per town, with the rule of
#   urbandrive/study/validation.py (the arm of highest mean validation success, then its
#   best seed); the rule and these keys were written before any run's validation result.
out: runs/study_generalist
results: results/generalist
frames: 20000
vae_options: {lr: 3.0e-4, warmup: 100, epochs: 15, stop_recon_r2: 0.8, stop_probe_r2: 0.8,
              min_recon_r2: 0.5}
episodes: 300
eval_episodes: 20
validation_nets: [procedural_900-919, bologna_acosta]
validation_episodes: 10
jobs: 2
env:
  observation:
    latent_extras: [speed, action]
eval_groups:
  bundled: [grid, lights, curvy, arterial, organic]
  procedural: [procedural_1000-1049]
  real cities: [bologna_pasubio, berlin_doerpfeldstr, hamburg_tavf]
agents:
  sac_vae: {algo: sac, obs: latent}
runs:
  - {towns: [procedural_0-0, procedural_0-3, procedural_0-15, procedural_0-63],
     agents: [sac_vae], seeds: [0, 1, 2]}
