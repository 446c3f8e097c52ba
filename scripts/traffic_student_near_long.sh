#!/usr/bin/env bash
# The privileged student in traffic, seventh arm: the sixth arm (scripts/traffic_student_near_signals.sh) with 10 DAgger iterations instead of 6, 200,000 steps instead of 120,000
# (studies/privileged_student_traffic_near.yml); then the same benchmark (20 episodes per
# cell, seeds 1000-1019) on lights, bologna_acosta and organic.
#
#   bash scripts/traffic_student_near_long.sh [RUN_DIR]          # resumable, cell by cell
#
# Raw output: results/traffic_student_near_long/.
set -euo pipefail
bash scripts/traffic_student_arm.sh traffic_student_near_long studies/privileged_student_traffic_near.yml 10 \
    "${1:-runs/traffic_student_near_long}" --imitate-hazard-weight 5
