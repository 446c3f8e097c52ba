# SAC on the town encoder over the procedural pool (the town-encoder issue, item 5): the
# generalisation study's 64-town arm (studies/generalist.yml) with the town encoder in
# place of the 64-town RGB VAE, as a row beside that arm on the same held-out groups.
#   python train.py study --config studies/generalist_town.yml      (resumable)
# Fixed before any of its runs trained: everything is studies/generalist.yml's
# (procedural seeds 0-63, 300 episodes, latent extras speed and action, 20 evaluation
# episodes per town, the same held-out groups and validation towns), except the VAE:
# the town encoder of studies/town_encoder.sh (runs/town_encoder/town.pt, the first
# approach, chosen before the second one's probes were read), used as it is and frozen.
# Its training towns were procedural seeds 0-199 and two real cities, none held out here.
out: runs/study_generalist_town
results: results/generalist_town
vae: runs/town_encoder/town.pt
episodes: 300
eval_episodes: 20
validation_nets: [procedural_900-919, bologna_acosta]
validation_episodes: 10
jobs: 1
env:
  observation:
    latent_extras: [speed, action]
eval_groups:
  bundled: [grid, lights, curvy, arterial, organic]
  procedural: [procedural_1000-1049]
  real cities: [bologna_pasubio, berlin_doerpfeldstr, hamburg_tavf]
agents:
  sac_town: {algo: sac, obs: latent}
runs:
  - {towns: [procedural_0-63], agents: [sac_town], seeds: [0, 1, 2]}
