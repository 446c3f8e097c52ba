#!/usr/bin/env bash
# The privileged student in traffic, second arm: as scripts/traffic_student.sh (the same
# DAgger budget and inputs), on procedural towns 0-63 drawn with traffic lights at every
# junction in half of them (studies/privileged_student_traffic_lights.yml); then the
# benchmark (20 episodes per cell, seeds 1000-1019) on lights, bologna_acosta (both
# light-controlled) and organic.
#
#   bash scripts/traffic_student_lights.sh [RUN_DIR]          # resumable, cell by cell
#
# Raw output: results/traffic_student_lights/.
set -euo pipefail
run=${1:-runs/traffic_student_lights}
results=results/traffic_student_lights
mkdir -p "$results"
python train.py agent --algo sac --obs kinematics --seed 0 \
    --imitate 6 --imitate-steps 20000 --imitate-noise 0.1 --episodes 0 \
    --config studies/privileged_student_traffic_lights.yml --out "$run" \
  || python train.py agent --resume "$run"
cp "$run/imitation.csv" "$run/config.yml" "$results/"
python evaluate.py benchmark "$run" --out "$results" --episodes 20 \
    --net lights --net bologna_acosta --net organic
