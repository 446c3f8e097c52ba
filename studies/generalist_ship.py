"""A generalist candidate on the generalisation study's held-out towns, and shipping it as
``urbandrive/pretrained/generalist/`` (issue 16, items 7 and 8).

    python studies/generalist_ship.py [--run RUN] [--jobs 2] [--package]

The candidate is ``--run``, or by default the run that ``train.py study --config
studies/generalist.yml --validate`` chose on the validation towns
(``results/generalist/validation.json``; the held-out towns play no part in the
choice). Each step is skipped when its output exists, so the script resumes:

1. its figures on the held-out towns of ``studies/generalist.yml`` (``eval_groups``) ->
   ``results/generalist/<run>_heldout/`` (``summary.json``, ``table.md``): for a run
   of the study, from the study's own evaluation (``raw/<run>/eval.json``, 20 episodes
   per town); for any other run, evaluated here (``named.json``: the bundled towns and the
   real cities, 20 episodes each; ``procedural.json``: the 50 held-out procedural towns, 4
   each; seeds from 1000);
2. with ``--package`` only: the package folder, ``agent.zip`` (the run's ``final.zip``),
   ``vae.pt``, ``config.yml`` (its VAE written as ``vae.pt``) and ``card.md`` with the
   measured table, whatever it says (the card is the honest account); an MP4 of the agent
   on a held-out real city (``runs/``) and a small GIF of its start in ``docs/img/``.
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
RESULTS = ROOT / "results/generalist"  # / <run name>_heldout
PACKAGE = ROOT / "urbandrive/pretrained/generalist"
STUDY = ROOT / "studies/generalist.yml"
NAMED_EPISODES, PROCEDURAL_EPISODES, SEED = 20, 4, 1000
VIDEO_CITY = "hamburg_tavf"
GIF_FRAMES, GIF_STRIDE = 450, 3  # the first 45 s, every third frame
GIF_COLOURS, GIF_STILL = 48, 12  # palette size; a change under 12 of 255 is noise


def held_out() -> dict[str, list[str]]:
    groups = yaml.safe_load(STUDY.read_text())["eval_groups"]
    first, last = map(int, groups["procedural"][0].removeprefix("procedural_").split("-"))
    return {"bundled": groups["bundled"], "real cities": groups["real cities"],
            "procedural": [f"procedural_{s}" for s in range(first, last + 1)]}


def evaluate(run: Path, nets: list[str], episodes: int, out: Path, jobs: int) -> None:
    if out.is_file():
        return
    args = [sys.executable, "evaluate.py", str(run), "--episodes", str(episodes), "--seed",
            str(SEED), "--jobs", str(jobs), "--out", str(out)]
    for net in nets:
        args += ["--net", net]
    subprocess.run(args, cwd=ROOT, check=True)


def procedural_paths(labels: list[str]) -> list[str]:
    from urbandrive.netgen import generate_town

    return [str(generate_town(int(label.split("_")[1]))) for label in labels]


def held_out_reports(run: Path, results: Path, jobs: int) -> dict[str, dict]:
    """Per held-out town label, its evaluation: the study's own if ``run`` is a study run,
    else one made here (module docstring)."""
    from urbandrive.netgen import town_label

    found = own_evaluation(run)
    if found is not None:
        files = [found]
    else:
        groups = held_out()
        evaluate(run, groups["bundled"] + groups["real cities"], NAMED_EPISODES,
                 results / "named.json", jobs)
        evaluate(run, procedural_paths(groups["procedural"]), PROCEDURAL_EPISODES,
                 results / "procedural.json", jobs)
        files = [results / "named.json", results / "procedural.json"]
    reports = {}
    for path in files:
        for per_net in json.loads(path.read_text()).values():
            reports.update({town_label(net): r for net, r in per_net.items()})
    return reports


def own_evaluation(run: Path) -> Path | None:
    """The run's held-out evaluation made beside the study's: the study's own
    (``raw/<run>/eval.json``), or one of ``references/*/`` whose run is this one."""
    if (RESULTS / "raw" / run.name / "eval.json").is_file():
        return RESULTS / "raw" / run.name / "eval.json"
    for file in sorted((RESULTS / "references").glob("*/*.json")):
        key = next(iter(json.loads(file.read_text())))
        if (ROOT / key).resolve() == run:
            return file
    return None


def summarise(run: Path, reports: dict[str, dict], source: str) -> dict:
    """Per group: success (episode-weighted), worst town, and infractions per km."""
    groups, out = held_out(), {}
    for group, towns in groups.items():
        summaries = [reports[t]["summary"] for t in towns if t in reports]  # as evaluated
        episodes = sum(s["episodes"] for s in summaries)
        km = sum(s["total_km"] for s in summaries)
        counts = {k: sum(s["infraction_counts"][k] for s in summaries)
                  for k in summaries[0]["infraction_counts"]}
        out[group] = {
            "towns": len(summaries), "episodes": episodes,
            "success_rate": sum(s["success_rate"] * s["episodes"] for s in summaries) / episodes,
            "worst_town_success": min(s["success_rate"] for s in summaries),
            "km": km, "per_km": {k: v / km for k, v in counts.items() if v},
        }
    per_town = {town: r["summary"]["success_rate"] for town, r in reports.items()}
    return {"run": str(run), "source": source, "groups": out, "per_town_success": per_town}


def chosen_run() -> Path:
    """The run the study's validation chose (``train.py study --validate``)."""
    choice = RESULTS / "validation.json"
    if not choice.is_file():
        sys.exit(f"no {choice.relative_to(ROOT)}: run python train.py study --config"
                 " studies/generalist.yml --validate first, or pass --run RUN")
    return ROOT / json.loads(choice.read_text())["chosen_run_dir"]


def table(summary: dict) -> str:
    rows = ["| held-out group | towns | episodes | success | worst town | infractions per km |",
            "|---|---|---|---|---|---|"]
    for group, g in summary["groups"].items():
        per_km = ", ".join(f"{k} {v:.2f}" for k, v in sorted(g["per_km"].items())) or "none"
        rows.append(f"| {group} | {g['towns']} | {g['episodes']} | {100 * g['success_rate']:.0f} %"
                    f" | {100 * g['worst_town_success']:.0f} % | {per_km} |")
    named = [f"{t} {100 * s:.0f} %" for t, s in summary["per_town_success"].items()
             if not t.startswith("procedural_")]
    return "\n".join(rows) + "\n\nPer named town: " + ", ".join(named) + ".\n"


def package(run: Path, summary_table: str) -> None:
    config = yaml.safe_load((run / "config.yml").read_text())
    vae = Path(config["env"]["observation"]["vae"])
    config["env"]["observation"]["vae"] = "vae.pt"
    PACKAGE.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(run / "final.zip", PACKAGE / "agent.zip")
    shutil.copyfile(vae, PACKAGE / "vae.pt")
    (PACKAGE / "config.yml").write_text(yaml.safe_dump(config, sort_keys=False))
    state = json.loads((run / "state.json").read_text())
    seeds = config["env"]["net"]["procedural"]["seeds"]
    method = ("DAgger from the scripted driver (`imitation` in `config.yml`,"
              " urbandrive/agents/imitation.py), no RL after it") if config.get("imitation") \
        else "SB3's SAC settings of the pipeline (`config.yml`)"
    card = (ROOT / "studies/generalist_card.md").read_text().format(
        method=method, towns=seeds[1] - seeds[0] + 1, first=seeds[0], last=seeds[1],
        seed=config["seed"],
        run=run.name, episodes=state["episodes"], steps=state["timesteps"],
        hours=state["wall_time"] / 3600.0, table=summary_table)
    (PACKAGE / "card.md").write_text(card)


def video(run: Path) -> None:
    mp4 = ROOT / f"runs/generalist_{VIDEO_CITY}.mp4"
    gif = ROOT / f"docs/img/generalist_{VIDEO_CITY}.gif"
    if not mp4.is_file():
        subprocess.run([sys.executable, "evaluate.py", str(run), "--net", VIDEO_CITY,
                        "--episodes", "1", "--seed", str(SEED), "--video", str(mp4)],
                       cwd=ROOT, check=True)
    if not gif.is_file():
        write_gif(mp4, gif)


def write_gif(mp4: Path, gif: Path) -> None:
    """A small GIF of the MP4: half size, every ``GIF_STRIDE``-th frame, one shared
    palette, and changes under ``GIF_STILL`` kept from the frame before (the MP4's noise),
    so that consecutive frames compress."""
    import cv2
    import numpy as np
    from PIL import Image

    capture, frames = cv2.VideoCapture(str(mp4)), []
    while len(frames) < GIF_FRAMES:
        ok, frame = capture.read()
        if not ok:
            break
        frames.append(cv2.cvtColor(frame[::2, ::2], cv2.COLOR_BGR2RGB).astype(np.int16))
    frames = frames[::GIF_STRIDE]
    palette = Image.fromarray(frames[len(frames) // 2].astype(np.uint8)).quantize(GIF_COLOURS)
    images, before = [], frames[0]
    for frame in frames:
        still = np.abs(frame - before).max(axis=2) < GIF_STILL
        frame[still] = before[still]
        before = frame
        images.append(Image.fromarray(frame.astype(np.uint8)).quantize(
            palette=palette, dither=Image.Dither.NONE))
    images[0].save(gif, save_all=True, append_images=images[1:], loop=0,
                   duration=int(100 * GIF_STRIDE), optimize=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--run", type=Path,
                        help="a run directory (default: the study's validated choice)")
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--package", action="store_true",
                        help="also write the package folder, the MP4 and the GIF")
    args = parser.parse_args()
    run = (args.run or chosen_run()).resolve()
    results = RESULTS / f"{run.name}_heldout"
    results.mkdir(parents=True, exist_ok=True)
    reports = held_out_reports(run, results, args.jobs)
    found = own_evaluation(run)
    source = str(found.relative_to(ROOT)) if found else "here"
    summary = summarise(run, reports, source)
    (results / "summary.json").write_text(json.dumps(summary, indent=1))
    (results / "table.md").write_text(table(summary))
    print(table(summary))
    if args.package:
        package(run, table(summary))
        video(run)


if __name__ == "__main__":
    main()
