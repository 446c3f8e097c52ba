#!/usr/bin/env bash
# The privileged diagnostic of distillation: DAgger from the scripted driver into a
# student that sees the kinematics and the route (studies/privileged_student_ARM.yml:
# route, the command and junction exits; path, also the lane centre line ahead), then
# its evaluation on held-out towns: the five bundled towns, procedural towns 1000-1019
# and the six real cities, 10 episodes each (seeds 1000-1009), with a route each episode.
# If the student misses 95 %, the loop or the labels are wrong, not the perception.
#
#   bash scripts/privileged_student.sh ARM [RUN_DIR [TRAIN FLAGS...]]   # resumable
#
# (from the repository root). TRAIN FLAGS go to train.py agent (e.g. --imitate-noise 0.1);
# NAME=... names the results folder (default: ARM); ITERATIONS=... the DAgger
# iterations (default 6); OBS=latent and CONFIG=studies/student_latent.yml (with --vae
# in TRAIN FLAGS) run the same loop and evaluation for a camera student on a VAE.
#
# Training towns: procedural 0-63, as the generalisation study's largest arm. Raw output:
# results/privileged_student/ARM/ (imitation.csv, config.yml, eval.json, eval.csv,
# train_towns.json, times).
set -euo pipefail
arm=$1
run=${2:-runs/privileged_student_$arm}
shift $(( $# < 2 ? $# : 2 ))
results=results/privileged_student/${NAME:-$arm}
mkdir -p "$results"
start=$(date +%s)
python train.py agent --algo sac --obs "${OBS:-kinematics}" --net procedural_0-63 --seed 0 \
    --imitate "${ITERATIONS:-6}" --imitate-steps 20000 --episodes 0 \
    --config "${CONFIG:-studies/privileged_student_$arm.yml}" --out "$run" "$@" \
  || python train.py agent --resume "$run"
trained=$(date +%s)
nets=(grid lights curvy arterial organic)
for seed in $(seq 1000 1019); do nets+=("procedural_$seed"); done
nets+=(wildau bad_hersfeld berlin_doerpfeldstr bologna_acosta bologna_pasubio hamburg_tavf)
args=()
for net in "${nets[@]}"; do args+=(--net "$net"); done
python evaluate.py "$run" "${args[@]}" --episodes 10 --seed 1000 --jobs 2 \
    --out "$results/eval.json" --csv "$results/eval.csv"
# four of its own training towns: does the student fit what it was taught?
python evaluate.py "$run" --net procedural_0 --net procedural_1 --net procedural_2 \
    --net procedural_3 --episodes 10 --seed 1000 --jobs 2 --out "$results/train_towns.json"
cp "$run/imitation.csv" "$run/config.yml" "$results/"
echo "{\"train_s\": $((trained - start)), \"evaluate_s\": $(($(date +%s) - trained))}" \
    > "$results/times.json"
