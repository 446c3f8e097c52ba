#!/bin/bash
# The town encoder's traffic probes (urbandrive/vae/probe.py): the lead vehicle's gap
# within 30 m (R^2) and the light ahead, red or green, within 40 m (a linear
# classifier's accuracy), fitted on the encoder's training frames (studies/town_encoder.sh)
# and scored on held-out frames in regular traffic (studies/town_encoder_regular.yml):
# the bundled towns with lights (lights, arterial), procedural towns 1000-1019 with lights
# at every junction, and the held-out real cities. Both VAEs, on the same frames.
#   bash studies/town_encoder_traffic.sh      (after studies/town_encoder.sh)
set -e
OUT=runs/town_encoder
H=runs/probe_heldout
RESULTS=results/town_encoder
mkdir -p $H $RESULTS
lit() {
  python -c "
from urbandrive.towns import town_paths
print(' '.join(f'--net {p}' for p in town_paths(
    [{'procedural': {'seeds': [1000, 1019], 'ranges': {'traffic_lights': 1.0}}}])))"
}
C="--semantic --config studies/town_encoder_regular.yml --seed 7"
[ -f $H/bundled_lights.npz ] || python train.py collect --net lights --net arterial --frames 3000 $C --out $H/bundled_lights.npz
[ -f $H/procedural_lights.npz ] || python train.py collect $(lit) --frames 4000 $C --out $H/procedural_lights.npz
[ -f $H/real_traffic.npz ] || python train.py collect --net bologna_pasubio --net berlin_doerpfeldstr --net hamburg_tavf --frames 3000 $C --out $H/real_traffic.npz
for vae in $OUT/town.pt urbandrive/pretrained/generalist/vae.pt; do
  name=$([ $vae = $OUT/town.pt ] && echo town || echo generalist_rgb)
  python -m urbandrive.vae.probe --vae $vae --data $OUT/procedural.npz --data $H/bundled_lights.npz \
    --data $H/procedural_lights.npz --data $H/real_traffic.npz --out $RESULTS/traffic_probe_$name.json
done
