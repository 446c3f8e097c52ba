#!/bin/bash
# The generalisation study's VAE, probed on held-out towns (issue 16, item 5): the
# lateral-offset and heading-error linear probe (urbandrive/vae/probe.py), fitted on the
# study's own training frames and scored on frames from towns no run trains on.
#   bash studies/generalist_probe.sh      (after train.py study --config studies/generalist.yml
#                                          has made runs/study_generalist/vae.pt)
set -e
P=runs/probe_heldout
mkdir -p $P results/generalist
[ -f $P/procedural.npz ] || python train.py collect --procedural 1000 1049 --frames 5000 --seed 7 --out $P/procedural.npz
[ -f $P/bundled.npz ] || python train.py collect --net grid --net curvy --net arterial --net organic --frames 4000 --seed 7 --out $P/bundled.npz
[ -f $P/real.npz ] || python train.py collect --net bologna_pasubio --net berlin_doerpfeldstr --net hamburg_tavf --frames 3000 --seed 7 --out $P/real.npz
python -m urbandrive.vae.probe --vae runs/study_generalist/vae.pt --data runs/study_generalist/frames.npz \
  --data $P/procedural.npz --data $P/bundled.npz --data $P/real.npz --out results/generalist/vae_probe.json
