#!/usr/bin/env bash
# The privileged student in traffic, fifth arm: as scripts/traffic_student_follow.sh
# (the same DAgger budget and towns, hazard steps weighing 5, vehicles and walkers on the
# path among the hazards), with the affordances_near extra beside the affordances
# (studies/privileged_student_traffic_near.yml), since the earlier arms braked late; then
# the same benchmark (20 episodes per cell, seeds 1000-1019) on lights, bologna_acosta and organic.
#
#   bash scripts/traffic_student_near.sh [RUN_DIR]          # resumable, cell by cell
#
# Raw output: results/traffic_student_near/.
set -euo pipefail
bash scripts/traffic_student_arm.sh traffic_student_near studies/privileged_student_traffic_near.yml 6 \
    "${1:-runs/traffic_student_near}" --imitate-hazard-weight 5 --imitate-hazards signal yield crossing follow
