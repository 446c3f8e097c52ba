#!/usr/bin/env bash
# The scripted driver on the privileged diagnostic's held-out towns (the reference the
# students are held to: scripts/privileged_student.sh): the five bundled towns,
# procedural towns 1000-1019 and the six real cities, 10 episodes each (seeds
# 1000-1009), with a route each episode. Raw output: results/privileged_student/scripted/.
#   bash scripts/scripted_reference.sh
set -euo pipefail
results=results/privileged_student/scripted
mkdir -p "$results"
nets=(grid lights curvy arterial organic)
for seed in $(seq 1000 1019); do nets+=("procedural_$seed"); done
nets+=(wildau bad_hersfeld berlin_doerpfeldstr bologna_acosta bologna_pasubio hamburg_tavf)
args=()
for net in "${nets[@]}"; do args+=(--net "$net"); done
python evaluate.py --driver scripted "${args[@]}" --episodes 10 --seed 1000 --jobs 2 \
    --config studies/privileged_student_route.yml --out "$results/eval.json" --csv "$results/eval.csv"
