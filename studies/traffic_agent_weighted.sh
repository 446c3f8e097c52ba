#!/bin/bash
# The traffic agent's second approach (issue 18, item 5): as studies/traffic_agent.sh, but
# the VAE's reconstruction loss weighs the pixels that other vehicles and signals drew
# 1 + 30 times (--vae-traffic-weight 30), so the latent keeps the cars the first
# approach's VAE dropped. Everything else (frames, mix, collision penalty, budget of at
# most 200 episodes, benchmark cells) is studies/traffic_agent.sh's.
#   bash studies/traffic_agent_weighted.sh SEED [SEED ...]
# The weight was fixed before any result was seen: on the training town's frames
# (grid, seed 0) vehicles and signals cover 0.73 % of the pixels, so at 30 they carry
# about a fifth of the weighted pixel mass.
set -e
for SEED in "$@"; do
  python train.py pipeline --config studies/traffic.yml --seed $SEED --max-episodes 200 \
    --vae-traffic-weight 30 --data-dir runs/traffic_w/data --model-dir runs/traffic_w/models \
    --run-dir runs/traffic_w
  python evaluate.py benchmark runs/traffic_w/sac_latent_grid_traffic_s$SEED --net grid \
    --net organic --out results/benchmark_traffic/sac_latent_grid_traffic_weighted_s$SEED
done
