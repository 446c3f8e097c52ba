#!/usr/bin/env bash
# The traffic student that sees what is on its driving line: the shipped recipe
# (scripts/traffic_student_std.sh: hazard weight 5, 6 iterations, standardised inputs)
# with the path_obstacle extra (studies/privileged_student_traffic_path.yml), benchmarked
# alone (results/NAME/) and with the shield's brake_path rules, which read that extra
# (results/NAME_shield/). Fixed before it ran.
#
#   bash scripts/traffic_student_path.sh [RUN_DIR [NAME]]
set -euo pipefail
run=${1:-runs/traffic_student_path} name=${2:-traffic_student_path}
bash scripts/traffic_student_arm.sh "$name" studies/privileged_student_traffic_path.yml 6 \
    "$run" --imitate-hazard-weight 5 \
    --hyperparams 'policy_kwargs={features_extractor: standardise}'
bash scripts/traffic_student_shield.sh "$run" "${name}_shield" brake_path
