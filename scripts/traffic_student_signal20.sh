#!/usr/bin/env bash
# The privileged student in traffic, tenth arm (after the ship choice): the third arm
# (scripts/traffic_student_hazard.sh) with only the red-light steps weighted, by 20
# (--imitate-hazards signal), since weighing every hazard step by 20 stopped it at red
# lights but drove worse elsewhere;
# then the same benchmark (20 episodes per cell, seeds 1000-1019) on lights,
# bologna_acosta and organic.
#
#   bash scripts/traffic_student_signal20.sh [RUN_DIR]          # resumable, cell by cell
#
# Raw output: results/traffic_student_signal20/.
set -euo pipefail
run=${1:-runs/traffic_student_signal20}
results=results/traffic_student_signal20
mkdir -p "$results"
python train.py agent --algo sac --obs kinematics --seed 0 \
    --imitate 6 --imitate-steps 20000 --imitate-noise 0.1 --imitate-hazard-weight 20 --imitate-hazards signal \
    --episodes 0 --config studies/privileged_student_traffic_lights.yml --out "$run" \
  || python train.py agent --resume "$run"
cp "$run/imitation.csv" "$run/config.yml" "$results/"
python evaluate.py benchmark "$run" --out "$results" --episodes 20 \
    --net lights --net bologna_acosta --net organic
