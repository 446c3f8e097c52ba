#!/bin/bash
# The town encoder, second approach (issue 39's probe targets): the same frames, model and
# held-out probes as studies/town_encoder.sh, trained so the affordances lead. The first
# encoder's history showed it underfit, not overfit (validation loss falling as fast as
# the training loss at epoch 8, the probe as poor on its own training towns, 0.65, as on
# held-out ones), and its affordance term was a few per cent of the loss (lateral offset
# in metres, weight 100, beside 4,096 pixels of classes and depth). Fixed before it ran:
# affordance weight 2000 (20x), classes 0.1 and depth 10 as before, lr 1e-3 (3x) with the
# same 100-batch warm-up, 12 epochs (8 before). Then both probes of the first encoder
# (the held-out lane pose and the traffic ones) on the same frames.
#   bash studies/town_encoder_afford.sh     (after studies/town_encoder.sh and
#                                            studies/town_encoder_traffic.sh; steps skipped
#                                            when their output exists)
set -e
OUT=runs/town_encoder
H=runs/probe_heldout
RESULTS=results/town_encoder
start=$(date +%s)
[ -f $OUT/town_afford.pt ] || python train.py vae --data $OUT/procedural.npz $OUT/real.npz \
  --out $OUT/town_afford.pt --epochs 12 --lr 1e-3 --warmup 100 --class-weight 0.1 \
  --depth-weight 10 --affordance-weight 2000
trained=$(date +%s)
python -m urbandrive.vae.probe --vae $OUT/town_afford.pt --data $OUT/procedural.npz \
  --data $H/procedural.npz --data $H/bundled.npz --data $H/real.npz \
  --out $RESULTS/probe_town_afford.json
python -m urbandrive.vae.probe --vae $OUT/town_afford.pt --data $OUT/procedural.npz \
  --data $H/bundled_lights.npz --data $H/procedural_lights.npz --data $H/real_traffic.npz \
  --out $RESULTS/traffic_probe_town_afford.json
cp $OUT/town_afford.history.csv $OUT/town_afford.recon.png $RESULTS/
echo "{\"train_s\": $((trained - start))}" > $RESULTS/times_afford.json
