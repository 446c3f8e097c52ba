"""The traffic student: choosing an arm on the validation town, its benchmark on held-out
towns, and shipping it as ``urbandrive/pretrained/traffic/`` (issue 41, item 4).

    python studies/traffic_ship.py [--package]

1. **Choice.** Every arm of the privileged traffic student (:data:`ARMS`, each a
   ``scripts/traffic_student*.sh`` run with its benchmark in ``results/<arm>/``) is judged
   on ``bologna_acosta``, the light-controlled validation town of
   ``studies/generalist.yml``: the highest mean success over its empty, regular and dense
   cells, ties broken by fewer red lights per km. The rule was fixed before the third arm
   ran; the held-out towns play no part. -> ``results/traffic_ship/validation.json``.
2. **Held-out benchmark** of the chosen run (NoCrash levels, 20 episodes per cell, seeds
   1000-1019; resumable cell by cell): :data:`HELD_OUT`, the real light-controlled
   cities no training or choice saw (``berlin_doerpfeldstr`` has sidewalks, so its
   levels bring pedestrians; it is run once more without them), and ``organic``, the
   new bundled town. -> ``results/traffic_ship/heldout/`` (and ``heldout_no_pedestrians/``).
3. With ``--package`` only: ``urbandrive/pretrained/traffic/`` with ``agent.zip`` (the
   run's ``final.zip``), ``config.yml`` and ``card.md`` with the held-out table, whatever
   it says. The agent is privileged: it sees the lane pose, the route and the
   affordances from the simulator, not the camera, so it has no ``vae.pt``.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "results/traffic_ship"
PACKAGE = ROOT / "urbandrive/pretrained/traffic"
ARMS = ("traffic_student", "traffic_student_lights", "traffic_student_hazard",
        "traffic_student_follow", "traffic_student_near")
VALIDATION_TOWN = "bologna_acosta"
HELD_OUT = ("bologna_pasubio", "hamburg_tavf", "berlin_doerpfeldstr", "organic")
WITH_SIDEWALKS = ("berlin_doerpfeldstr",)
LEVELS = ("empty", "regular", "dense")
EPISODES, SEED = 20, 1000


def validation_scores() -> dict[str, dict[str, float]]:
    """Per arm with a finished validation benchmark: its mean success and red lights per
    km over the validation town's cells."""
    scores = {}
    for arm in ARMS:
        cells = [ROOT / f"results/{arm}/cells/{VALIDATION_TOWN}_{lv}.json" for lv in LEVELS]
        if not all(c.is_file() for c in cells):
            continue
        loaded = [json.loads(c.read_text()) for c in cells]
        scores[arm] = {
            "success": sum(c["success_rate"] for c in loaded) / len(loaded),
            "red_lights_per_km": sum(c["red_lights_per_km"] for c in loaded) / len(loaded)}
    return scores


def choose() -> str:
    scores = validation_scores()
    if not scores:
        sys.exit("no arm has a benchmark on the validation town yet: run the"
                 " scripts/traffic_student*.sh first")
    chosen = max(scores, key=lambda a: (scores[a]["success"], -scores[a]["red_lights_per_km"]))
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "validation.json").write_text(json.dumps(
        {"validation_town": VALIDATION_TOWN, "levels": LEVELS, "scores": scores,
         "chosen": chosen, "run": f"runs/{chosen}"}, indent=1) + "\n")
    return chosen


def benchmark(run: Path, nets: tuple[str, ...], out: Path, pedestrians: bool = True) -> None:
    args = [sys.executable, "evaluate.py", "benchmark", str(run), "--out", str(out),
            "--episodes", str(EPISODES), "--seed", str(SEED)]
    for net in nets:
        args += ["--net", net]
    if not pedestrians:
        args.append("--no-pedestrians")
    subprocess.run(args, cwd=ROOT, check=True)


def reuse_cells(arm: str, out: Path, town: str) -> None:
    """The arm's own cells of ``town`` (the same episodes and seeds), so they are not run
    again."""
    (out / "cells").mkdir(parents=True, exist_ok=True)
    for level in LEVELS:
        cell = ROOT / f"results/{arm}/cells/{town}_{level}.json"
        if cell.is_file() and not (out / "cells" / cell.name).is_file():
            shutil.copyfile(cell, out / "cells" / cell.name)


def package(arm: str, held_out_table: str, plain_table: str) -> None:
    run = ROOT / "runs" / arm
    config = yaml.safe_load((run / "config.yml").read_text())
    PACKAGE.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(run / "final.zip", PACKAGE / "agent.zip")
    (PACKAGE / "config.yml").write_text(yaml.safe_dump(config, sort_keys=False))
    log = (run / "imitation.csv").read_text().strip().splitlines()
    wall = float(log[-1].split(",")[-1])
    card = (ROOT / "studies/traffic_card.md").read_text().format(
        arm=arm, imitation=json.dumps(config["imitation"]), seed=config["seed"],
        net=json.dumps(config["env"]["net"]), traffic=json.dumps(config["env"]["traffic"]),
        extras=", ".join(config["env"]["observation"]["latent_extras"]),
        minutes=wall / 60.0, table=held_out_table, plain=plain_table)
    (PACKAGE / "card.md").write_text(card)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--package", action="store_true",
                        help="also write urbandrive/pretrained/traffic/")
    args = parser.parse_args()
    arm = choose()
    print(f"chosen on {VALIDATION_TOWN}: {arm}")
    run = ROOT / "runs" / arm
    held_out, plain = RESULTS / "heldout", RESULTS / "heldout_no_pedestrians"
    reuse_cells(arm, held_out, "organic")
    benchmark(run, HELD_OUT, held_out)
    benchmark(run, WITH_SIDEWALKS, plain, pedestrians=False)
    if args.package:
        package(arm, (held_out / "table.md").read_text(), (plain / "table.md").read_text())


if __name__ == "__main__":
    main()
