#!/usr/bin/env bash
# The privileged student in traffic, fifth arm: as scripts/traffic_student_follow.sh
# (the same DAgger budget and towns, hazard steps weighing 5, vehicles and walkers on the
# path among the hazards), with the affordances_near extra beside the affordances
# (studies/privileged_student_traffic_near.yml), since the earlier arms braked late; then
# the same benchmark (20 episodes per cell, seeds 1000-1019) on lights, bologna_acosta and organic.
#
#   bash scripts/traffic_student_near.sh [RUN_DIR]          # resumable, cell by cell
#
# Raw output: results/traffic_student_near/.
set -euo pipefail
run=${1:-runs/traffic_student_near}
results=results/traffic_student_near
mkdir -p "$results"
python train.py agent --algo sac --obs kinematics --seed 0 \
    --imitate 6 --imitate-steps 20000 --imitate-noise 0.1 --imitate-hazard-weight 5 \
    --imitate-hazards signal yield crossing follow \
    --episodes 0 --config studies/privileged_student_traffic_near.yml --out "$run" \
  || python train.py agent --resume "$run"
cp "$run/imitation.csv" "$run/config.yml" "$results/"
python evaluate.py benchmark "$run" --out "$results" --episodes 20 \
    --net lights --net bologna_acosta --net organic
