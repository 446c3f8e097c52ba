#!/usr/bin/env bash
# One arm of the privileged traffic student: DAgger from the scripted driver (SAC actor,
# --obs kinematics, seed 0, 20,000 steps per iteration, DART 0.1, no RL after it) on the
# config's towns and traffic, resumed when its run folder exists; then the arms' benchmark
# (20 episodes per cell, seeds 1000-1019) on lights, bologna_acosta and organic.
#
#   bash scripts/traffic_student_arm.sh NAME CONFIG ITERATIONS RUN_DIR [TRAIN FLAGS...]
#
# The scripts/traffic_student_<arm>.sh call it with their own settings. Raw output:
# results/NAME/.
set -euo pipefail
name=$1 config=$2 iterations=$3 run=$4
shift 4
results=results/$name
mkdir -p "$results"
python train.py agent --algo sac --obs kinematics --seed 0 \
    --imitate "$iterations" --imitate-steps 20000 --imitate-noise 0.1 "$@" \
    --episodes 0 --config "$config" --out "$run" \
  || python train.py agent --resume "$run"
cp "$run/imitation.csv" "$run/config.yml" "$results/"
python evaluate.py benchmark "$run" --out "$results" --episodes 20 \
    --net lights --net bologna_acosta --net organic
