#!/usr/bin/env bash
# The privileged student in traffic, eighth arm: the third arm
# (scripts/traffic_student_hazard.sh: hazard steps weighing 5, the second arm's inputs and
# towns) with "closing" among the hazards: the steps where a vehicle or walker on the path
# makes the expert slow down (its follow limit below the ego's speed plus 1 m/s), since
# the earlier students barely used the lead gap (their throttle at 0.5 m behind a stopped
# car -0.1 to -0.3, the teacher's -1); then the same benchmark (20 episodes per cell,
# seeds 1000-1019) on lights, bologna_acosta and organic.
#
#   bash scripts/traffic_student_closing.sh [RUN_DIR]          # resumable, cell by cell
#
# Raw output: results/traffic_student_closing/.
set -euo pipefail
bash scripts/traffic_student_arm.sh traffic_student_closing studies/privileged_student_traffic_lights.yml 6 \
    "${1:-runs/traffic_student_closing}" --imitate-hazard-weight 5 --imitate-hazards signal yield crossing closing
