#!/usr/bin/env bash
# The privileged diagnostic of distillation in traffic: DAgger from the scripted driver
# (6 iterations of 20,000 steps, DART steering noise 0.1) into a student that sees the
# kinematics, the route and the affordances (studies/privileged_student_traffic.yml), in
# a traffic mix with pedestrians, on procedural towns 0-63; then the NoCrash-style
# benchmark (empty / regular / dense, with the levels' pedestrians, 20 episodes per cell,
# seeds 1000-1019) on towns it never saw: the bundled organic, arterial (sidewalks) and
# lights (traffic lights), procedural towns 1000-1002, and the real city bologna_acosta
# (light-controlled).
#
#   bash scripts/traffic_student.sh [RUN_DIR]          # resumable, cell by cell
#
# Raw output: results/traffic_student/ (imitation.csv, config.yml, cells/, table.md,
# benchmark.json, times.json).
set -euo pipefail
run=${1:-runs/traffic_student}
results=results/traffic_student
mkdir -p "$results"
start=$(date +%s)
python train.py agent --algo sac --obs kinematics --net procedural_0-63 --seed 0 \
    --imitate 6 --imitate-steps 20000 --imitate-noise 0.1 --episodes 0 \
    --config studies/privileged_student_traffic.yml --out "$run" \
  || python train.py agent --resume "$run"
trained=$(date +%s)
cp "$run/imitation.csv" "$run/config.yml" "$results/"
python evaluate.py benchmark "$run" --out "$results" --episodes 20 \
    --net organic --net arterial --net lights --net procedural_1000 --net procedural_1001 \
    --net procedural_1002 --net bologna_acosta
echo "{\"train_s\": $((trained - start)), \"benchmark_s\": $(($(date +%s) - trained))}" \
    > "$results/times.json"
