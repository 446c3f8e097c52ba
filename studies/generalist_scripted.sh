#!/bin/bash
# The scripted reference driver on the generalisation study's held-out towns (issue 16's
# target: >= 95 % on every held-out town, no traceback): the same towns, episodes and
# evaluation seed as the study's runs, so train.py study --report puts it beside them
# (any references/NAME/eval.json of a study's results is a reference row of groups.md).
#   bash studies/generalist_scripted.sh       (resumes from its .parts folder if stopped)
set -e
OUT=docs/results/generalist/references/scripted
mkdir -p $OUT
NETS=$(python -c "
from urbandrive.study.spec import expand_towns, load_study
study = load_study('studies/generalist.yml')
print(' '.join(f'--net {net}' for net in expand_towns(study['eval_nets'])))
print(study['eval_episodes'], study['eval_seed'])" )
read -r -a ARGS <<< "$(echo "$NETS" | head -1)"
read -r EPISODES SEED <<< "$(echo "$NETS" | tail -1)"
python evaluate.py --driver scripted "${ARGS[@]}" --episodes "$EPISODES" --seed "$SEED" \
  --jobs 1 --out $OUT/eval.json
