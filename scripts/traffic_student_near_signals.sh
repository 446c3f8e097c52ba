#!/usr/bin/env bash
# The privileged student in traffic, sixth arm: the fifth arm's inputs (the
# affordances_near extra) with the third arm's hazards (signal, yield, crossing; weight
# 5), the two that helped most
# (studies/privileged_student_traffic_near.yml); then the same benchmark (20 episodes per
# cell, seeds 1000-1019) on lights, bologna_acosta and organic.
#
#   bash scripts/traffic_student_near_signals.sh [RUN_DIR]          # resumable, cell by cell
#
# Raw output: results/traffic_student_near_signals/.
set -euo pipefail
run=${1:-runs/traffic_student_near_signals}
results=results/traffic_student_near_signals
mkdir -p "$results"
python train.py agent --algo sac --obs kinematics --seed 0 \
    --imitate 6 --imitate-steps 20000 --imitate-noise 0.1 --imitate-hazard-weight 5 \
    --episodes 0 --config studies/privileged_student_traffic_near.yml --out "$run" \
  || python train.py agent --resume "$run"
cp "$run/imitation.csv" "$run/config.yml" "$results/"
python evaluate.py benchmark "$run" --out "$results" --episodes 20 \
    --net lights --net bologna_acosta --net organic
