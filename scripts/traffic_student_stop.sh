#!/usr/bin/env bash
# The traffic student taught a safer stop at red lights: the shipped recipe
# (scripts/traffic_student_std.sh) with the expert's stop at a red line 2 m farther back
# (DriverOptions.stop_margin) and its last approach at most 1 m/s per metre left
# (stop_approach), so its throttle labels fall smoothly to a stop instead of jumping
# from full throttle to full brake within a metre of the line, where the shipped student
# crept over (studies/traffic_student_trace.py, docs/traffic.md). Fixed before it ran.
#
#   bash scripts/traffic_student_stop.sh [RUN_DIR [NAME]]
#
# Raw output: results/NAME/ (default traffic_student_stop).
set -euo pipefail
bash scripts/traffic_student_arm.sh "${2:-traffic_student_stop}" \
    studies/privileged_student_traffic_line.yml 6 \
    "${1:-runs/traffic_student_stop}" --imitate-hazard-weight 5 \
    --hyperparams 'policy_kwargs={features_extractor: standardise}' \
    --imitate-expert stop_margin=2.0 stop_approach=1.0
