#!/usr/bin/env bash
# The traffic student with standardised inputs: the shipped recipe
# (scripts/traffic_student_line.sh: studies/privileged_student_traffic_line.yml, hazard
# weight 5, 6 iterations) with the standardise features extractor, whose statistics
# DAgger fixes from its first iteration's expert data. It lifted the privileged
# diagnostic from 99 / 92 / 95 % to 98 / 99 / 98 % over 3 seeds (docs/generalist.md).
#
#   bash scripts/traffic_student_std.sh [RUN_DIR [NAME]]
#
# Raw output: results/NAME/ (default traffic_student_std).
set -euo pipefail
bash scripts/traffic_student_arm.sh "${2:-traffic_student_std}" \
    studies/privileged_student_traffic_line.yml 6 \
    "${1:-runs/traffic_student_std}" --imitate-hazard-weight 5 \
    --hyperparams 'policy_kwargs={features_extractor: standardise}'
