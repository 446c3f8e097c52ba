#!/bin/bash
# Does SUMO's traffic give way to the ego once SUMO knows its route, and does the
# scripted driver cope with pedestrians? The scripted driver with a route each episode,
# 50 seeded episodes per cell (seeds 1000-1049), regular and dense traffic:
#   route/              SUMO holds the ego's route (studies/route.yml), vehicles only, on
#                       every bundled town and the lights grid of benchmark_scripted.sh;
#   route_not_in_sumo/  the same, SUMO not told the route (studies/route_not_in_sumo.yml);
#   pedestrians/        SUMO holds the route, with the levels' pedestrians, on the towns
#                       with sidewalks: arterial and a procedural town with sidewalks,
#                       crossings and lights (its net and ranges beside the cells).
# Resumes cell by cell.   bash studies/benchmark_ego_route.sh
set -e
OUT=results/benchmark_ego_route
grid=results/benchmark_scripted/town_s0.net.xml
towns=(--net grid --net lights --net curvy --net arterial --net organic --net $grid)
for arm in route route_not_in_sumo; do
  python evaluate.py benchmark scripted --out $OUT/$arm --config studies/$arm.yml \
    "${towns[@]}" --traffic regular --traffic dense --episodes 50 --no-pedestrians
done
walk=$OUT/pedestrians
mkdir -p $walk
if [ ! -f $walk/town_s1.net.xml ]; then
  printf 'layouts: [grid]\nlanes: [1, 2]\nlane_width: [3.2, 3.2]\nblock_length: [90.0, 110.0]\ngrid_junctions: [4, 4]\ncurved_share: [0.0, 0.0]\nsidewalks: 1.0\nlefthand: 0.0\ntraffic_lights: 1.0\nroundabout_share: [0.0, 0.0]\n' \
    > $walk/town_s1.ranges.yml
  python -m urbandrive.nets generate --seed 1 --out $walk --ranges $walk/town_s1.ranges.yml
fi
python evaluate.py benchmark scripted --out $walk --config studies/route.yml \
  --net arterial --net $walk/town_s1.net.xml --traffic regular --traffic dense --episodes 50
