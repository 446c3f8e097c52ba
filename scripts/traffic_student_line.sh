#!/usr/bin/env bash
# The traffic student on the driving line (studies/privileged_student_traffic_line.yml):
# the shipped arm's recipe (hazard weight 5, 6 iterations) with route.path_line driving.
#
#   bash scripts/traffic_student_line.sh [RUN_DIR [NAME]]
#
# Raw output: results/NAME/ (default traffic_student_line; traffic_student_line_taper is
# the same after the inside shift's taper, 2026-12-24).
set -euo pipefail
bash scripts/traffic_student_arm.sh "${2:-traffic_student_line}" \
    studies/privileged_student_traffic_line.yml 6 \
    "${1:-runs/traffic_student_line}" --imitate-hazard-weight 5
