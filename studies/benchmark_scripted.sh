#!/bin/bash
# The scripted reference driver's row of the NoCrash-style benchmark (issue 18): every
# bundled town (lights among them) and a procedural grid with lights at every junction, traffic empty,
# regular and dense, 25 seeded episodes per cell. Resumes cell by cell.
#   bash studies/benchmark_scripted.sh
set -e
OUT=results/benchmark_scripted
mkdir -p $OUT
if [ ! -f $OUT/town_s0.net.xml ]; then
  printf 'layouts: [grid]\nlanes: [1, 1]\nlane_width: [3.2, 3.2]\nblock_length: [110.0, 110.0]\ngrid_junctions: [4, 4]\ncurved_share: [0.0, 0.0]\nsidewalks: 0.0\nlefthand: 0.0\ntraffic_lights: 1.0\nroundabout_share: [0.0, 0.0]\n' \
    > $OUT/town_s0.ranges.yml
  python -m urbandrive.nets generate --seed 0 --out $OUT --ranges $OUT/town_s0.ranges.yml
fi
python evaluate.py benchmark scripted --out $OUT --net grid --net lights --net curvy \
  --net arterial --net organic --net $OUT/town_s0.net.xml
