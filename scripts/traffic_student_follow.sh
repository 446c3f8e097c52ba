#!/usr/bin/env bash
# The privileged student in traffic, fourth arm: as scripts/traffic_student_hazard.sh
# (the same DAgger budget, inputs and towns, hazard steps weighing 5), with a vehicle or
# walker on the path within 40 m counted as a hazard too (--imitate-hazards signal yield
# crossing follow), since the earlier arms drove into stopped cars ahead; then the same
# benchmark (20 episodes per cell, seeds 1000-1019) on lights, bologna_acosta and organic.
#
#   bash scripts/traffic_student_follow.sh [RUN_DIR]          # resumable, cell by cell
#
# Raw output: results/traffic_student_follow/.
set -euo pipefail
bash scripts/traffic_student_arm.sh traffic_student_follow studies/privileged_student_traffic_lights.yml 6 \
    "${1:-runs/traffic_student_follow}" --imitate-hazard-weight 5 --imitate-hazards signal yield crossing follow
