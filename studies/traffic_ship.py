"""The traffic student: choosing an arm on the validation town, its benchmark on held-out
towns, and shipping it as ``urbandrive/pretrained/traffic/`` (issue 41, item 4).

    python studies/traffic_ship.py [--package]
    python studies/traffic_ship.py --seed 1 & python studies/traffic_ship.py --seed 2
        # one seed's steps only (2 and 3), e.g. two at once on two cores

1. **Choice.** Every arm of the privileged traffic student (:data:`ARMS`, each a
   ``scripts/traffic_student*.sh`` run with its benchmark in ``results/<arm>/``) is judged
   on ``bologna_acosta``, the light-controlled validation town of
   ``studies/generalist.yml``: the highest mean success over its empty, regular and dense
   cells, ties broken by fewer red lights per km. The rule was fixed before the third arm
   ran; the held-out towns play no part. -> ``results/traffic_ship/validation.json``.
2. **Seeds.** The chosen arm trained again with seeds 1 and 2 (its own command, the seed
   and the run folder changed: ``runs/<arm>_s<seed>``; resumable).
3. **Held-out benchmark** of each seed's run (NoCrash levels, 20 episodes per cell,
   episode seeds 1000-1019; resumable cell by cell): :data:`HELD_OUT`, the real
   light-controlled cities no training or choice saw (``berlin_doerpfeldstr`` has
   sidewalks, so its levels bring pedestrians; it is run once more without them), and
   ``organic``, the new bundled town of the traffic benchmark (not held out: every arm
   was benchmarked and traced there, so the summary marks it).
   -> ``results/traffic_ship/heldout_s<seed>/`` (and ``heldout_no_pedestrians_s<seed>/``),
   ``summary.md`` over the seeds.
**Generations.** ``--generation line`` runs the same steps once more, after the env's
route path became the scripted driver's driving line (``route.path_line: driving``,
2026-12-24): the candidates are the shipped arm and the arm trained on the driving
line (:data:`LINE_ARMS`), the rule the same, the results in
``results/traffic_ship_line/``. The rule was fixed before that arm's validation cells
were read. With ``--package``, the winner is shipped, whichever it is.
``--generation roundabout`` runs them after the roundabout fixes of the route and of
the affordances' path ahead (CHANGELOG, 2026-12-24): the candidates are the shipped
agent, benchmarked again on the validation town with the fixed env
(``traffic_student_line_taper_rbenv``, the run ``runs/traffic_student_line_taper``),
and the shipped recipe trained again with the fixed env (``traffic_student_rb2``). If
the shipped agent wins, it stays and nothing is trained or benchmarked. The rule is
the same, fixed before either was benchmarked; results in ``results/traffic_ship_rb/``.
(``traffic_student_rb``, the recipe trained after the route's fix only, is reported
beside them, not a candidate: its env still cut the affordances' path short.)
``--generation std`` runs them for the shipped recipe with standardised inputs (the
``standardise`` features extractor, ``scripts/traffic_student_std.sh``): the candidates
are the shipped ``traffic_student_rb2`` and ``traffic_student_std``, the rule the same,
fixed before the latter's validation cells were read; results in
``results/traffic_ship_std/``. ``--generation stop``: the shipped ``traffic_student_std``
against ``traffic_student_stop``, the same recipe taught by an expert that stops 2 m
farther before a red line and approaches it slowly (``scripts/traffic_student_stop.sh``),
the rule the same, fixed before the latter's validation cells were read; results in
``results/traffic_ship_stop/``. ``--generation shield``: the shipped
``traffic_student_std`` alone and with the emergency-brake shield
(``urbandrive/agents/shield.py``, ``evaluate.py benchmark --shield``), and
``traffic_student_stop`` with it (:data:`SHIELDED`: an arm and the run it shields; each
seed's run is the unshielded arm's), the rule the same, fixed before the shielded arms'
validation cells were read; results in ``results/traffic_ship_shield/``. A shielded
winner ships with its rules in its config (``shield: brake``), so evaluating it applies
the shield. ``--generation yield``: the shielded student against the same with the
shield's ``brake_yield`` rules (also giving way at a junction that is not clear;
``scripts/traffic_student_shield.sh``), after traces of the shielded student's remaining
collisions on ``hamburg_tavf``; the rule the same, fixed before the new arm's validation
cells were read; results in ``results/traffic_ship_yield/``. ``--generation path``: the
shipped shielded student against ``traffic_student_path`` (the recipe with the
``path_obstacle`` extra, ``scripts/traffic_student_path.sh``) alone and with the shield's
``brake_path`` rules, after a trace of the shipped agent's collisions on the validation
town found the teacher braking for cars the lane-based lead gap missed; the rule the
same, fixed before the new arms' validation cells were read; results in
``results/traffic_ship_path/``. ``--generation hold``: the shipped path student with
``brake_path`` against the same run with the shield's ``brake_hold`` rules (also holding
the brake while standing close behind a vehicle or walker), after a trace of the shipped
agent on the validation town found a stopped ego creeping into the car ahead (the
shield held only while the ego closed on it); the rule the same, fixed before the new
arm's validation cells were read; results in ``results/traffic_ship_hold/``.

4. With ``--package`` only: ``urbandrive/pretrained/traffic/`` with ``agent.zip`` (seed
   0's ``final.zip``, the seed fixed before any result), ``config.yml`` and ``card.md``
   with the held-out tables, whatever they say. The agent is privileged: it sees the lane
   pose, the route and the affordances from the simulator, not the camera, so it has no
   ``vae.pt``.
"""

from __future__ import annotations

import argparse
import json
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "results/traffic_ship"
PACKAGE = ROOT / "urbandrive/pretrained/traffic"
ARMS = ("traffic_student", "traffic_student_lights", "traffic_student_hazard",
        "traffic_student_follow", "traffic_student_near", "traffic_student_near_signals",
        "traffic_student_near_long")
LINE_ARMS = ("traffic_student_hazard", "traffic_student_line_taper")
ROUNDABOUT_ARMS = ("traffic_student_line_taper_rbenv", "traffic_student_rb2")
STD_ARMS = ("traffic_student_rb2", "traffic_student_std")
STOP_ARMS = ("traffic_student_std", "traffic_student_stop")
SHIELD_ARMS = ("traffic_student_std", "traffic_student_std_shield",
               "traffic_student_stop_shield")
YIELD_ARMS = ("traffic_student_std_shield", "traffic_student_std_yield")
PATH_ARMS = ("traffic_student_std_shield", "traffic_student_path",
             "traffic_student_path_shield")
HOLD_ARMS = ("traffic_student_path_shield", "traffic_student_path_hold")
SHIELDED = {  # a shielded arm: its run's arm and the shield's rules
    "traffic_student_std_shield": ("traffic_student_std", "brake"),
    "traffic_student_stop_shield": ("traffic_student_stop", "brake"),
    "traffic_student_std_yield": ("traffic_student_std", "brake_yield"),
    "traffic_student_path_shield": ("traffic_student_path", "brake_path"),
    "traffic_student_path_hold": ("traffic_student_path", "brake_hold")}
# per generation: its candidates, its folder, and the shipped agent among them (which,
# when chosen, stays: nothing is trained or benchmarked)
GENERATIONS = {"centre": (ARMS, RESULTS, None),
               "line": (LINE_ARMS, ROOT / "results/traffic_ship_line", None),
               "roundabout": (ROUNDABOUT_ARMS, ROOT / "results/traffic_ship_rb",
                              "traffic_student_line_taper_rbenv"),
               "std": (STD_ARMS, ROOT / "results/traffic_ship_std", "traffic_student_rb2"),
               "stop": (STOP_ARMS, ROOT / "results/traffic_ship_stop", "traffic_student_std"),
               "shield": (SHIELD_ARMS, ROOT / "results/traffic_ship_shield",
                          "traffic_student_std"),
               "yield": (YIELD_ARMS, ROOT / "results/traffic_ship_yield",
                         "traffic_student_std_shield"),
               "path": (PATH_ARMS, ROOT / "results/traffic_ship_path",
                        "traffic_student_std_shield"),
               "hold": (HOLD_ARMS, ROOT / "results/traffic_ship_hold",
                        "traffic_student_path_shield")}
COMMAND = "python studies/traffic_ship.py"
VALIDATION_TOWN = "bologna_acosta"
HELD_OUT = ("bologna_pasubio", "hamburg_tavf", "berlin_doerpfeldstr", "organic")
WITH_SIDEWALKS = ("berlin_doerpfeldstr",)
SEEN = ("organic",)  # benchmarked for every arm: reported, not held out
LEVELS = ("empty", "regular", "dense")
EPISODES, SEED = 20, 1000
SEEDS = (0, 1, 2)
SHIELD_NOTE = ("- **Shield:** its throttle passes an emergency-brake shield, a rule on its own"
               " inputs that\n  brakes when {what} needs more than 2.5 m/s^2 to stop for"
               "\n  (`urbandrive/agents/shield.py`, rules `{rules}`, named in its config)."
               " Below that the\n  student drives alone.\n")
SHIELD_WHAT = {"brake": "the lead vehicle or a red light",
               "brake_yield": "the lead vehicle, a red light or a junction that is not clear",
               "brake_path": "the lead vehicle, a vehicle or walker on its driving line or a"
                             " red light",
               "brake_hold": "the lead vehicle, a vehicle or walker on its driving line or a"
                             " red light (and it holds the brake while standing close behind"
                             " one)"}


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
         "chosen": chosen, "run": f"runs/{SHIELDED.get(chosen, (chosen,))[0]}",
         "shield": chosen in SHIELDED}, indent=1) + "\n")
    return chosen


def seed_run(arm: str, seed: int) -> Path:
    """The arm's run for ``seed`` (seed 0: the arm's own), trained here when it is not
    finished: the arm's command with another seed and folder, or its resume. A shielded
    arm's run is its unshielded arm's."""
    arm = SHIELDED.get(arm, (arm,))[0]
    own = ROOT / "runs" / arm
    if seed == 0:
        return own
    run = ROOT / "runs" / f"{arm}_s{seed}"
    if (run / "final.zip").is_file():
        return run
    if (run / "config.yml").is_file():
        subprocess.run([sys.executable, "train.py", "agent", "--resume", str(run)], cwd=ROOT,
                       check=True)
        return run
    words = shlex.split((own / "command.txt").read_text())[2:]  # less "python train.py"
    words = words[1:] if words[0] == "agent" else words
    words[words.index("--seed") + 1] = str(seed)
    words[words.index("--out") + 1] = str(run.relative_to(ROOT))
    subprocess.run([sys.executable, "train.py", "agent", *words], cwd=ROOT, check=True)
    return run


def benchmark(run: Path, nets: tuple[str, ...], out: Path, pedestrians: bool = True,
              shield: str | None = None) -> None:
    args = [sys.executable, "evaluate.py", "benchmark", str(run.relative_to(ROOT)),
            "--out", str(out.relative_to(ROOT)),
            "--episodes", str(EPISODES), "--seed", str(SEED),
            *(["--shield", shield] if shield else [])]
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


def seeds_summary(arm: str) -> str:
    """Per held-out town and level, the success of each seed, and the collisions and red
    lights per km over the seeds (summary.md)."""
    rows = ["| town | level | success per seed | collisions per km | red lights per km |",
            "|---|---|---|---|---|"]
    for folder, mark in (("heldout", ""), ("heldout_no_pedestrians", " (no pedestrians)")):
        towns = HELD_OUT if folder == "heldout" else WITH_SIDEWALKS
        for town in towns:
            seen = " (seen by the arms)" if town in SEEN else ""
            for level in LEVELS:
                cells = [RESULTS / f"{folder}_s{s}/cells/{town}_{level}.json" for s in SEEDS]
                found = [json.loads(c.read_text()) for c in cells if c.is_file()]
                if not found:
                    continue
                km = sum(c["km"] for c in found)
                collisions = sum(c["collisions_per_km"] * c["km"] for c in found) / km
                reds = sum(c["red_lights_per_km"] * c["km"] for c in found) / km
                success = " / ".join(f"{100 * c['success_rate']:.0f} %" for c in found)
                rows.append(f"| {town}{mark}{seen} | {level} | {success} | {collisions:.2f} |"
                            f" {reds:.2f} |")
    cities = [json.loads((RESULTS / f"heldout_s{s}/cells/{town}_{level}.json").read_text())
              ["success_rate"] for s in SEEDS for town in HELD_OUT if town not in SEEN
              for level in LEVELS
              if (RESULTS / f"heldout_s{s}/cells/{town}_{level}.json").is_file()]
    mean = (f"\nMean success over the held-out cities' cells and seeds (with pedestrians):"
            f" {100 * sum(cities) / len(cities):.0f} %.\n") if cities else ""
    return (f"The traffic student `{arm}`, seeds {', '.join(map(str, SEEDS))}, on the held-out"
            " towns (20 episodes per cell; per km over the seeds' episodes).\n\n"
            + "\n".join(rows) + "\n" + mean)


def package(arm: str, summary: str, shipped: str, shipped_plain: str) -> None:
    run = ROOT / "runs" / SHIELDED.get(arm, (arm,))[0]
    config = yaml.safe_load((run / "config.yml").read_text())
    if arm in SHIELDED:
        config["shield"] = SHIELDED[arm][1]  # evaluating the shipped agent applies it
    PACKAGE.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(run / "final.zip", PACKAGE / "agent.zip")
    (PACKAGE / "config.yml").write_text(yaml.safe_dump(config, sort_keys=False))
    log = (run / "imitation.csv").read_text().strip().splitlines()
    wall = float(log[-1].split(",")[-1])
    card = (ROOT / "studies/traffic_card.md").read_text().format(
        arm=arm, imitation=json.dumps(config["imitation"]), seed=config["seed"],
        net=json.dumps(config["env"]["net"]), traffic=json.dumps(config["env"]["traffic"]),
        extras=", ".join(config["env"]["observation"]["latent_extras"]),
        minutes=wall / 60.0, summary=summary, shipped=shipped, plain=shipped_plain,
        results=RESULTS.relative_to(ROOT), command=COMMAND,
        shield=SHIELD_NOTE.format(what=SHIELD_WHAT[SHIELDED[arm][1]], rules=SHIELDED[arm][1])
        if arm in SHIELDED else "")
    (PACKAGE / "card.md").write_text(card)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--package", action="store_true",
                        help="also write urbandrive/pretrained/traffic/")
    parser.add_argument("--seed", type=int, action="append", choices=SEEDS,
                        help="only this seed's training and benchmark (default: all)")
    parser.add_argument("--generation", choices=tuple(GENERATIONS), default="centre",
                        help="which candidates and results folder (see the docstring)")
    args = parser.parse_args()
    global ARMS, RESULTS, COMMAND  # the generation's candidates and folder, for every step
    ARMS, RESULTS, shipped = GENERATIONS[args.generation]
    COMMAND = "python studies/traffic_ship.py" + (
        "" if args.generation == "centre" else f" --generation {args.generation}")
    arm = choose()
    print(f"chosen on {VALIDATION_TOWN}: {arm}")
    if arm == shipped:
        print("the shipped agent is chosen: it stays, nothing to train or benchmark")
        return
    for seed in args.seed or SEEDS:
        run = seed_run(arm, seed)
        held_out = RESULTS / f"heldout_s{seed}"
        if seed == 0:
            reuse_cells(arm, held_out, "organic")
        shield = SHIELDED[arm][1] if arm in SHIELDED else None
        benchmark(run, HELD_OUT, held_out, shield=shield)
        benchmark(run, WITH_SIDEWALKS, RESULTS / f"heldout_no_pedestrians_s{seed}",
                  pedestrians=False, shield=shield)
    if args.seed:
        return
    summary = seeds_summary(arm)
    (RESULTS / "summary.md").write_text(summary)
    print(summary)
    if args.package:
        package(arm, summary, (RESULTS / "heldout_s0/table.md").read_text(),
                (RESULTS / "heldout_no_pedestrians_s0/table.md").read_text())


if __name__ == "__main__":
    main()
