#!/usr/bin/env bash
# The privileged student in traffic, ninth arm (after the ship choice): the third arm
# (scripts/traffic_student_hazard.sh) with the hazard steps weighing 20 instead of 5,
# since the shipped third arm still brakes too little for red lights and stopped cars;
# then the same benchmark (20 episodes per cell, seeds 1000-1019) on lights,
# bologna_acosta and organic.
#
#   bash scripts/traffic_student_hazard20.sh [RUN_DIR]          # resumable, cell by cell
#
# Raw output: results/traffic_student_hazard20/.
set -euo pipefail
bash scripts/traffic_student_arm.sh traffic_student_hazard20 studies/privileged_student_traffic_lights.yml 6 \
    "${1:-runs/traffic_student_hazard20}" --imitate-hazard-weight 20
