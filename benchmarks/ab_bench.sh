#!/bin/bash
# Paired A/B benchmark of two versions on one machine: OLD is a worktree of the earlier
# commit (python -m urbandrive.bench there, as it was), NEW this checkout; the runs
# alternate so that both see the same load. Writes OUT/{A,B}<round>.json.
#   git worktree add /tmp/old 33e931e
#   bash benchmarks/ab_bench.sh /tmp/old . VAE.pt results/bench/ab_0.1.0_0.2.0 3
set -euo pipefail
OLD=$1 NEW=$2 VAE=$3 OUT=$(realpath -m "$4") ROUNDS=${5:-2}
mkdir -p "$OUT"
ARGS="--steps 5000 --net grid --obs camera --obs latent --obs kinematics --traffic 0 --vae $(realpath "$VAE")"
for round in $(seq 1 "$ROUNDS"); do
  (cd "$OLD" && python -m urbandrive.bench $ARGS --out "$OUT/A$round.json" > /dev/null)
  (cd "$NEW" && urbandrive bench $ARGS --out "$OUT/B$round.json" > /dev/null)
done
