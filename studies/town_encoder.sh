#!/bin/bash
# The town encoder (issue: an encoder that carries what driving needs): the paper's VAE
# with heads for the semantic pass's classes, its depth and the per-frame affordances
# (urbandrive/vae/model.py, TownTargets), trained offline on frames from 200 procedural
# towns with every generator feature (half of them with traffic lights) and the real
# cities' training split, then frozen. Fixed before any result: the towns below, 20,000
# procedural and 4,000 real frames in a traffic mix (studies/town_encoder_collect.yml),
# 8 epochs at lr 3e-4 with a 100-batch warm-up (the generalisation study's VAE settings,
# fewer epochs for the 2-core budget), weights classes 0.1, depth 10, affordances 100
# (each term near the reconstruction's size once trained).
#
# The held-out towns are the generalisation study's (studies/generalist.yml): procedural
# 1000-1049, the bundled towns, the real cities bologna_pasubio, berlin_doerpfeldstr and
# hamburg_tavf; bologna_acosta (its validation town) and procedural 900-919 are not
# used. Training real cities: wildau, bad_hersfeld. The linear probe
# (urbandrive/vae/probe.py) is fitted on the training frames and scored on the held-out
# ones, for the town encoder and for the shipped generalist's RGB VAE, on the same frames.
#   bash studies/town_encoder.sh        (each step skipped when its output exists)
set -e
OUT=runs/town_encoder
RESULTS=results/town_encoder
mkdir -p $OUT $RESULTS
towns() {  # the nets of procedural seeds $1-$2 with traffic lights drawn at 0.5, as --net flags
  python -c "
from urbandrive.towns import town_paths
print(' '.join(f'--net {p}' for p in town_paths(
    [{'procedural': {'seeds': [$1, $2], 'ranges': {'traffic_lights': 0.5}}}])))"
}
start=$(date +%s)
[ -f $OUT/procedural.npz ] || python train.py collect $(towns 0 199) --frames 20000 --seed 3 \
  --semantic --config studies/town_encoder_collect.yml --out $OUT/procedural.npz
[ -f $OUT/real.npz ] || python train.py collect --net wildau --net bad_hersfeld --frames 4000 \
  --seed 3 --semantic --config studies/town_encoder_collect.yml --out $OUT/real.npz
collected=$(date +%s)
[ -f $OUT/town.pt ] || python train.py vae --data $OUT/procedural.npz $OUT/real.npz \
  --out $OUT/town.pt --epochs 8 --lr 3e-4 --warmup 100 --class-weight 0.1 --depth-weight 10 \
  --affordance-weight 100
trained=$(date +%s)
H=runs/probe_heldout  # the generalisation study's held-out frames (studies/generalist_probe.sh)
mkdir -p $H
[ -f $H/procedural.npz ] || python train.py collect --procedural 1000 1049 --frames 5000 --seed 7 --out $H/procedural.npz
[ -f $H/bundled.npz ] || python train.py collect --net grid --net curvy --net arterial --net organic --frames 4000 --seed 7 --out $H/bundled.npz
[ -f $H/real.npz ] || python train.py collect --net bologna_pasubio --net berlin_doerpfeldstr --net hamburg_tavf --frames 3000 --seed 7 --out $H/real.npz
for vae in $OUT/town.pt urbandrive/pretrained/generalist/vae.pt; do
  name=$([ $vae = $OUT/town.pt ] && echo town || echo generalist_rgb)
  python -m urbandrive.vae.probe --vae $vae --data $OUT/procedural.npz --data $H/procedural.npz \
    --data $H/bundled.npz --data $H/real.npz --out $RESULTS/probe_$name.json
done
cp $OUT/town.history.csv $OUT/town.recon.png $RESULTS/
echo "{\"collect_s\": $((collected - start)), \"train_s\": $((trained - collected))}" > $RESULTS/times.json
