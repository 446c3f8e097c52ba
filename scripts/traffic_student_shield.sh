#!/usr/bin/env bash
# A trained traffic student with the emergency-brake shield (urbandrive/agents/shield.py)
# on the arms' benchmark (20 episodes per cell, seeds 1000-1019, lights, bologna_acosta and
# organic; scripts/traffic_student_arm.sh). Nothing is trained.
#
#   bash scripts/traffic_student_shield.sh RUN NAME [RULES]
#
# RULES: brake (the lead vehicle and red lights; default), brake_yield (also giving way),
# brake_path (also what is on the driving line) or brake_hold (brake_path, and holding
# while standing close behind).
# traffic_student_std_shield and traffic_student_stop_shield are the std and stop runs with
# brake; traffic_student_std_yield the std run with brake_yield; traffic_student_path_shield
# and traffic_student_path_hold the path run with brake_path and brake_hold. Raw output: results/NAME/.
set -euo pipefail
run=$1 name=$2 rules=${3:-brake}
python evaluate.py benchmark "$run" --out "results/$name" --episodes 20 \
    --net lights --net bologna_acosta --net organic --shield "$rules"
