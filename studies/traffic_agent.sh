#!/bin/bash
# SAC + VAE trained in traffic (issue 18, item 5), and the NoCrash-style benchmark of it,
# of the same pipeline trained in empty towns, and of the scripted driver.
#   bash studies/traffic_agent.sh SEED [SEED ...]
# Budget fixed before any result was seen: the pipeline's defaults (frames, VAE, stop on
# competence) with at most 200 episodes; benchmark on grid (the training town) and
# organic (new), 25 episodes per cell.
set -e
for SEED in "$@"; do
  python train.py pipeline --config studies/traffic.yml --seed $SEED --max-episodes 200 \
    --data-dir runs/traffic/data --model-dir runs/traffic/models --run-dir runs/traffic
  python train.py pipeline --seed $SEED --data-dir runs/traffic/data \
    --model-dir runs/traffic/models --run-dir runs/traffic
  for RUN in sac_latent_grid_traffic_s$SEED sac_latent_grid_s$SEED; do
    python evaluate.py benchmark runs/traffic/$RUN --net grid --net organic \
      --out results/benchmark_traffic/$RUN
  done
done
