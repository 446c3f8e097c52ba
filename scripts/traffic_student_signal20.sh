#!/usr/bin/env bash
# The privileged student in traffic, tenth arm (after the ship choice): the third arm
# (scripts/traffic_student_hazard.sh) with only the red-light steps weighted, by 20
# (--imitate-hazards signal), since weighing every hazard step by 20 stopped it at red
# lights but drove worse elsewhere;
# then the same benchmark (20 episodes per cell, seeds 1000-1019) on lights,
# bologna_acosta and organic.
#
#   bash scripts/traffic_student_signal20.sh [RUN_DIR]          # resumable, cell by cell
#
# Raw output: results/traffic_student_signal20/.
set -euo pipefail
bash scripts/traffic_student_arm.sh traffic_student_signal20 studies/privileged_student_traffic_lights.yml 6 \
    "${1:-runs/traffic_student_signal20}" --imitate-hazard-weight 20 --imitate-hazards signal
