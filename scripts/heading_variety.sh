#!/bin/bash
# Does more heading variety in the frames lift the heading probe? (run on 2026-12-14, version 0.1.0)
# Frames with twice the collection driver's steering noise and drift rate, a VAE on
# them, the probe. Ran with both pixel-baseline study runs sharing the CPU, so the VAE
# got 15 epochs in its 1,500 s. Output: heading_variety.log, heading_variety_probe.json.
# (The probe's third dataset there, data/frames_grid.npz, held frames of an earlier
# renderer at the time: that row is not comparable.)
set -e
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1
DRIVER="steer_noise=0.06 drift_rate=0.3 drift_offset=[0.5,1.5] drift_duration=[0.5,2.0]"
python train.py collect --net grid --frames 10000 --seed 0 --out data/exp_frames_grid_varied.npz --driver $DRIVER
python train.py collect --net curvy --frames 4000 --seed 1 --out data/exp_frames_curvy_varied.npz --driver $DRIVER
python train.py vae --data data/exp_frames_grid_varied.npz --out models/exp_vae_grid_varied.pt --time-limit 1500
python -m urbandrive.vae.probe --vae models/exp_vae_grid_varied.pt --data data/exp_frames_grid_varied.npz \
    --data data/exp_frames_curvy_varied.npz --out results/vae/experiments/heading_variety_probe.json
