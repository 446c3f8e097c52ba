#!/usr/bin/env bash
# The privileged student in traffic, ninth arm (after the ship choice): the third arm
# (scripts/traffic_student_hazard.sh) with the hazard steps weighing 20 instead of 5,
# since the shipped third arm still brakes too little for red lights and stopped cars;
# then the same benchmark (20 episodes per cell, seeds 1000-1019) on lights,
# bologna_acosta and organic.
#
#   bash scripts/traffic_student_hazard20.sh [RUN_DIR]          # resumable, cell by cell
#
# Raw output: results/traffic_student_hazard20/.
set -euo pipefail
run=${1:-runs/traffic_student_hazard20}
results=results/traffic_student_hazard20
mkdir -p "$results"
python train.py agent --algo sac --obs kinematics --seed 0 \
    --imitate 6 --imitate-steps 20000 --imitate-noise 0.1 --imitate-hazard-weight 20 \
    --episodes 0 --config studies/privileged_student_traffic_lights.yml --out "$run" \
  || python train.py agent --resume "$run"
cp "$run/imitation.csv" "$run/config.yml" "$results/"
python evaluate.py benchmark "$run" --out "$results" --episodes 20 \
    --net lights --net bologna_acosta --net organic
