#!/bin/bash
# Does SUMO's traffic give way to the ego once SUMO knows its route? The scripted
# driver on every bundled town and the lights grid of studies/benchmark_scripted.sh, in
# regular and dense traffic, 50 seeded episodes per cell (seeds 1000-1049), with a route
# each episode: SUMO told the route (studies/route.yml) against not told
# (studies/route_not_in_sumo.yml). Resumes cell by cell.
#   bash studies/benchmark_ego_route.sh
set -e
OUT=results/benchmark_ego_route
grid=results/benchmark_scripted/town_s0.net.xml
for arm in route route_not_in_sumo; do
  python evaluate.py benchmark scripted --out $OUT/$arm --config studies/$arm.yml \
    --net grid --net lights --net curvy --net arterial --net organic --net $grid \
    --traffic regular --traffic dense --episodes 50
done
