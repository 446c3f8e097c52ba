#!/bin/bash
# The scripted reference driver on the generalisation study's held-out towns (issue 16's
# target: >= 95 % on every held-out town, no traceback): the same towns, episodes and
# evaluation seed as the study's runs, so train.py study --report puts it beside them
# (the JSON files of a study's results/references/NAME/ are a row of groups.md).
#   bash studies/generalist_scripted.sh       (resumes from its .parts folder if stopped;
#                                             delete eval.json to measure again)
set -e
OUT=results/generalist/references/scripted
mkdir -p $OUT
NETS=$(python -c "
from urbandrive.study.spec import expand_towns, load_study
study = load_study('studies/generalist.yml')
print(' '.join(f'--net {net}' for net in expand_towns(study['eval_nets'])))
print(study['eval_episodes'], study['eval_seed'])" )
read -r -a ARGS <<< "$(echo "$NETS" | head -1)"
read -r EPISODES SEED <<< "$(echo "$NETS" | tail -1)"
[ -f $OUT/eval.json ] || python evaluate.py --driver scripted "${ARGS[@]}" --episodes "$EPISODES" --seed "$SEED" \
  --jobs 1 --out $OUT/eval.json
python - <<'PY' > $OUT/table.md
from pathlib import Path

from urbandrive.study.groups import ALL, group_labels, reference_evaluations, reference_rows
from urbandrive.study.spec import load_study

study = load_study("studies/generalist.yml")
groups = group_labels(study["eval_groups"])
groups[ALL] = [label for towns in groups.values() for label in towns]
found = reference_evaluations(Path("results/generalist/references"))
row = reference_rows({"scripted": found["scripted"]}, groups)[0]
print("| held-out group | towns | success | worst town | infractions per km |")
print("|---|---|---|---|---|")
for name, group in row["groups"].items():
    per_km = ", ".join(f"{k} {v:.3f}" for k, v in group["infractions_per_km"].items() if v > 0)
    worst = group["worst_town"]
    print(f"| {name} | {group['towns_evaluated']} | {group['success'] * 100:.1f} % |"
          f" {worst['success'] * 100:.0f} % ({worst['town']}) | {per_km or 'none'} |")
PY
cat $OUT/table.md
