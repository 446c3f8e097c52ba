# The generalisation experiment (issue 16): SAC + VAE trained on 1, 4, 16 and 64
# procedural towns, 3 seeds each, the same budget for every arm; every run evaluated on
# held-out towns that no run trains on and that no configuration was picked on.
#   python train.py study --config studies/generalist.yml      (resumable; --ray for a cluster)
# Fixed before any result of it was seen:
# - training pools: procedural seeds 0, 0-3, 0-15, 0-63 (nested, so a larger pool holds
#   the smaller ones); one VAE for all arms, on 20,000 frames from the 64 towns, trained
#   with the pipeline's VAE settings (lr 1e-3, 100-batch warm-up, at most 15 epochs, stop
#   at reconstruction and probe R^2 0.8), so the arms differ in the policy's towns only;
# - budget: 300 episodes per run, from an exploratory run on 16 towns whose training
#   return rose until about episode 75, then levelled off (docs/generalist.md);
# - held out: the five bundled towns (lights added before any run of the study on
#   version-4 towns), procedural seeds 1000-1049, and three published
#   real-city nets (bologna_pasubio, berlin_doerpfeldstr, hamburg_tavf). wildau needs a
#   raster larger than one image and is left out until rasters are tiled;
# - validation, for any choice of configuration: procedural seeds 900-919 and
#   bologna_acosta (never in this file's evaluation).
out: runs/study_generalist
results: docs/results/generalist
frames: 20000
vae_options: {lr: 1.0e-3, warmup: 100, epochs: 15, stop_recon_r2: 0.8, stop_probe_r2: 0.8}
episodes: 300
eval_episodes: 20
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
