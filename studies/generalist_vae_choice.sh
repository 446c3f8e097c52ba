#!/bin/bash
# The generalisation study's VAE settings, chosen on its own training frames (issue 16).
# The study's first VAE, with the pipeline's settings (lr 1e-3, 100-batch warm-up), stayed
# on the mean-image plateau on the 64 towns' 20,000 frames (reconstruction R^2 0.00 for 7
# epochs, then stopped by patience; its history is lr1e-3_warmup100.history.csv). This trains
# two other learning rates on the same frames, seed and caps, one after the other, and
# keeps each one's epoch history; the study takes the first that reaches the quality
# stops, else the higher final reconstruction R^2 (validation frames of the training towns
# only: no held-out town is involved).
#   bash studies/generalist_vae_choice.sh   (after the study's frames exist; ~20 min)
set -e
OUT=runs/generalist_vae_choice
RES=results/generalist/vae_choice
mkdir -p $OUT $RES
for arm in "lr1e-4 --lr 0.0001 --warmup 0" "lr3e-4 --lr 0.0003 --warmup 100"; do
  set -- $arm
  name=$1; shift
  [ -f $OUT/$name.pt ] || python train.py vae --data runs/study_generalist/frames.npz \
    --out $OUT/$name.pt "$@" --epochs 15 --stop-recon-r2 0.8 --stop-probe-r2 0.8 \
    > $OUT/$name.log 2>&1
  cp $OUT/$name.history.csv $RES/$name.history.csv
done
