#!/usr/bin/env bash
# The privileged student in traffic, third arm: as scripts/traffic_student_lights.sh (the
# same DAgger budget, inputs and towns, half of them lit), with the steps where the
# expert must stop ahead (a red light, a junction or a crossing not clear) weighing 5
# times the others in the loss (--imitate-hazard-weight 5), since the second arm braked
# late for red lights; then the same benchmark (20 episodes per cell, seeds 1000-1019)
# on lights, bologna_acosta and organic.
#
#   bash scripts/traffic_student_hazard.sh [RUN_DIR]          # resumable, cell by cell
#
# Raw output: results/traffic_student_hazard/.
set -euo pipefail
bash scripts/traffic_student_arm.sh traffic_student_hazard studies/privileged_student_traffic_lights.yml 6 \
    "${1:-runs/traffic_student_hazard}" --imitate-hazard-weight 5
