#!/usr/bin/env bash
# The privileged student in traffic, seventh arm: the sixth arm (scripts/traffic_student_near_signals.sh) with 10 DAgger iterations instead of 6, 200,000 steps instead of 120,000
# (studies/privileged_student_traffic_near.yml); then the same benchmark (20 episodes per
# cell, seeds 1000-1019) on lights, bologna_acosta and organic.
#
#   bash scripts/traffic_student_near_long.sh [RUN_DIR]          # resumable, cell by cell
#
# Raw output: results/traffic_student_near_long/.
set -euo pipefail
run=${1:-runs/traffic_student_near_long}
results=results/traffic_student_near_long
mkdir -p "$results"
python train.py agent --algo sac --obs kinematics --seed 0 \
    --imitate 10 --imitate-steps 20000 --imitate-noise 0.1 --imitate-hazard-weight 5 \
    --episodes 0 --config studies/privileged_student_traffic_near.yml --out "$run" \
  || python train.py agent --resume "$run"
cp "$run/imitation.csv" "$run/config.yml" "$results/"
python evaluate.py benchmark "$run" --out "$results" --episodes 20 \
    --net lights --net bologna_acosta --net organic
