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
bash scripts/traffic_student_arm.sh traffic_student_near_signals studies/privileged_student_traffic_near.yml 6 \
    "${1:-runs/traffic_student_near_signals}" --imitate-hazard-weight 5
