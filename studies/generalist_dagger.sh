#!/bin/bash
# The second way to a driver for any town (issue 16): DAgger from the scripted driver
# (train.py agent --imitate, urbandrive/agents/imitation.py) on the generalisation
# study's 64 training towns and its VAE, with the study's observation (latent, speed,
# last action). Fixed before any of its results: 10 iterations of 10,000 steps, the
# module's defaults, no RL after it (--episodes 0), seeds 0-2. Each run is evaluated on
# the study's validation towns (10 episodes per town, for the choice of what to ship)
# and on its held-out towns (20 per town, as the study's runs), so its figures sit
# beside the study's arms. Each step is skipped when its output exists (resumable).
#   bash studies/generalist_dagger.sh [SEED ...]      (default: 0 1 2)
set -e
OUT=runs/dagger
RESULTS=docs/results/generalist  # dagger/ (training logs), validation/outside/dagger64/,
mkdir -p $OUT                     # references/dagger64/ (held-out, a row of groups.md)
VAE=runs/study_generalist/vae.pt  # train.py study --config studies/generalist.yml makes it
towns() {  # the nets of a study key (eval_nets or validation_nets), as --net flags
  python -c "
from urbandrive.study.spec import expand_towns, load_study
print(' '.join(f'--net {n}' for n in expand_towns(load_study('studies/generalist.yml')['$1'])))"
}
for SEED in ${@:-0 1 2}; do
  RUN=$OUT/dagger64_s$SEED
  if [ ! -f $RUN/final.zip ]; then
    if [ -f $RUN/config.yml ]; then python train.py agent --resume $RUN
    else python train.py agent --algo sac --obs latent --procedural 0 63 --vae $VAE \
           --latent-extras speed action --imitate 10 --imitate-steps 10000 --episodes 0 \
           --seed $SEED --out $RUN
    fi
  fi
  mkdir -p $RESULTS/dagger/dagger64_s$SEED $RESULTS/validation/outside/dagger64 \
    $RESULTS/references/dagger64
  cp $RUN/config.yml $RUN/state.json $RUN/imitation.csv $RESULTS/dagger/dagger64_s$SEED/
  V=$RESULTS/validation/outside/dagger64/s$SEED.json
  [ -f $V ] || python evaluate.py $RUN $(towns validation_nets) --episodes 10 --seed 1000 \
    --jobs 1 --out $V
  H=$RESULTS/references/dagger64/s$SEED.json
  [ -f $H ] || python evaluate.py $RUN $(towns eval_nets) --episodes 20 --seed 1000 \
    --jobs 1 --out $H
done
