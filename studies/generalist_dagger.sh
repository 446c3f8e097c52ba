#!/bin/bash
# The second way to a driver for any town (issue 16): DAgger from the scripted driver
# (train.py agent --imitate, urbandrive/agents/imitation.py) on the generalisation
# study's 64 training towns and its VAE, with the study's observation (latent, speed,
# last action). Fixed before any of its results: 10 iterations of 10,000 steps, the
# module's defaults, no RL after it (--episodes 0), seeds 0-2. Each run is evaluated on
# the study's validation towns (10 episodes per town, for the choice of what to ship);
# with HELD_OUT=1, once the validation has chosen it, also on the held-out towns (20 per
# town, as the study's runs), so its figures sit beside the study's arms in groups.md.
# Each step is skipped when its output exists (resumable).
#   bash studies/generalist_dagger.sh [SEED ...]      (default: 0 1 2)
#   HELD_OUT=1 bash studies/generalist_dagger.sh
#   TURNS=prefer_straight bash studies/generalist_dagger.sh   the arm dagger64_straight:
#     the expert goes straight, else right, else left (--imitate-turns), a second
#     configuration chosen between on the validation towns (added after the first arm's
#     training log showed its student rarely finishing an episode, before any
#     validation result of either)
set -e
OUT=runs/dagger
RESULTS=results/generalist  # dagger/ (training logs), validation/outside/ARM/,
mkdir -p $OUT                     # references/ARM/ (held-out, a row of groups.md)
VAE=runs/study_generalist/vae.pt  # train.py study --config studies/generalist.yml makes it
towns() {  # the nets of a study key (eval_nets or validation_nets), as --net flags
  python -c "
from urbandrive.study.spec import expand_towns, load_study
print(' '.join(f'--net {n}' for n in expand_towns(load_study('studies/generalist.yml')['$1'])))"
}
TURNS=${TURNS:-random}
ARM=dagger64$([ "$TURNS" = random ] || echo _straight)
for SEED in ${@:-0 1 2}; do
  RUN=$OUT/${ARM}_s$SEED
  if [ ! -f $RUN/final.zip ]; then
    if [ -f $RUN/config.yml ]; then python train.py agent --resume $RUN
    else python train.py agent --algo sac --obs latent --procedural 0 63 --vae $VAE \
           --latent-extras speed action --imitate 10 --imitate-steps 10000 \
           --imitate-turns $TURNS --episodes 0 --seed $SEED --out $RUN
    fi
  fi
  mkdir -p $RESULTS/dagger/${ARM}_s$SEED $RESULTS/validation/outside/$ARM \
    $RESULTS/references/$ARM
  cp $RUN/config.yml $RUN/state.json $RUN/imitation.csv $RESULTS/dagger/${ARM}_s$SEED/
  V=$RESULTS/validation/outside/$ARM/s$SEED.json
  [ -f $V ] || python evaluate.py $RUN $(towns validation_nets) --episodes 10 --seed 1000 \
    --jobs 1 --out $V
  H=$RESULTS/references/$ARM/s$SEED.json  # held out: only once validation chose it
  if [ -n "$HELD_OUT" ] && [ ! -f $H ]; then
    python evaluate.py $RUN $(towns eval_nets) --episodes 20 --seed 1000 --jobs 1 --out $H
  fi
done
