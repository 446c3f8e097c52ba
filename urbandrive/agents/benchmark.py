"""A NoCrash-style benchmark (Codevilla et al., 2019) on SUMO towns.

``python evaluate.py benchmark RUN_OR_DRIVER --out DIR [--net TOWN ...]``

A cell is (town, traffic level); each runs the same seeded start points (``--episodes``,
25 by default, seeds ``--seed`` + i) for a trained run or the scripted driver. An
episode succeeds only as the env's success (the time limit or an arrival, no ending
infraction, 100 m of road covered) with no red light run on the way. Traffic levels are
densities of SUMO vehicles per km of drivable lane (:data:`TRAFFIC_LEVELS`) and of
pedestrians per km of sidewalk (:data:`PEDESTRIAN_LEVELS`; ``--no-pedestrians`` leaves
them out; a town without sidewalks has none). A collision with a pedestrian is a
collision.

Every cell is written to ``DIR/cells/<town>_<level>.json`` as it finishes (atomically),
so an interrupted benchmark resumes cell by cell; ``DIR/benchmark.json`` and
``DIR/table.md`` are rebuilt from the cells. The driving score follows the CARLA
leaderboard's form: the road covered as a share of what the episode allows (its time at
``reward.v_target``), times a factor per infraction (:data:`PENALTIES`); a town with no
traffic lights is marked so in the table, since its red-light column cannot count.
"""

from __future__ import annotations

import json
import logging
from pathlib import Path
from typing import Any

import numpy as np

from urbandrive.agents.evaluation import evaluate_run, evaluate_scripted
from urbandrive.agents.run import RunDir
from urbandrive.config import DEFAULT_CONFIG, TRAFFIC_LEVELS, traffic_level
from urbandrive.io import atomic_write_text
from urbandrive.metrics import EpisodeRecord
from urbandrive.sim.traffic import pedestrian_count, traffic_count

logger = logging.getLogger(__name__)

PENALTIES = {"collision": 0.60, "red_light": 0.70, "off_road": 0.65, "wrong_way": 0.65,
             "stuck": 0.80, "sim_error": 0.80}  # CARLA leaderboard factors where it has one


def episode_score(record: EpisodeRecord, possible: float) -> float:
    """Road covered over the possible [0, 1], times the factor of each infraction."""
    completion = min(record.road_covered / possible, 1.0) if possible > 0 else 0.0
    factor = PENALTIES["red_light"] ** record.red_lights
    if record.reason in PENALTIES:
        factor *= PENALTIES[record.reason]
    return completion * factor


def cell_summary(records: list[EpisodeRecord], possible: float) -> dict[str, Any]:
    km = sum(r.distance for r in records) / 1000.0
    collisions = sum(r.reason == "collision" for r in records)
    red_lights = sum(r.red_lights for r in records)
    others = sum(r.reason in PENALTIES and r.reason != "collision" for r in records)
    return {
        "episodes": len(records),
        "success_rate": float(np.mean([r.success and r.red_lights == 0 for r in records])),
        "collisions_per_km": collisions / km if km else float("nan"),
        "red_lights_per_km": red_lights / km if km else float("nan"),
        "infractions_per_km": (collisions + red_lights + others) / km if km else float("nan"),
        "driving_score": float(np.mean([episode_score(r, possible) for r in records])),
        "km": km,
    }


def run_benchmark(subject: str, towns: list[str], levels: list[str], episodes: int,
                  seed: int, out: Path, overrides: dict | None = None,
                  pedestrians: bool = True, shield: bool | str = False) -> dict[str, Any]:
    """Every (town, level) cell not already in ``out/cells``; returns the whole report.
    ``overrides``: env settings for every cell (e.g. a route), over the subject's own;
    ``pedestrians``: the levels with their pedestrians (else vehicles only); ``shield``:
    a run's student with the emergency-brake shield (:mod:`urbandrive.agents.shield`)."""
    from urbandrive.sim.network import load_network
    from urbandrive.towns import town_file

    possible = (DEFAULT_CONFIG["termination"]["max_episode_steps"]
                * DEFAULT_CONFIG["sim"]["step_length"] * DEFAULT_CONFIG["reward"]["v_target"])
    cells = out / "cells"
    cells.mkdir(parents=True, exist_ok=True)
    for town in towns:
        network = load_network(town_file(town))  # a bundled, real or procedural name
        lights = network.has_traffic_lights
        for level in levels:
            path = cells / f"{Path(town).name.split('.')[0]}_{level}.json"
            if path.is_file():
                continue
            traffic = traffic_level(level, pedestrians)
            records = _episodes(subject, town, episodes, seed, traffic, overrides, shield)
            cell = {"town": town, "level": level, "traffic_lights": lights,
                    "vehicles": traffic_count({"traffic": {**traffic, "mix": []}}, network),
                    "pedestrians": pedestrian_count({"traffic": traffic}, network),
                    **cell_summary(records, possible),
                    "records": [r.as_row() for r in records]}
            atomic_write_text(path, json.dumps(cell, indent=2))
            logger.info(f"{path.stem}: success {cell['success_rate'] * 100:.0f} %, score"
                        f" {cell['driving_score']:.2f}")
    return write_report(subject, out)


def _episodes(subject: str, town: str, episodes: int, seed: int, traffic: dict[str, Any],
              overrides: dict | None, shield: bool | str = False) -> list[EpisodeRecord]:
    if subject == "scripted":
        return evaluate_scripted(town, episodes, seed, overrides, traffic=traffic)
    return evaluate_run(subject, town, episodes, seed, traffic=traffic, overrides=overrides,
                        shield=shield)


def write_report(subject: str, out: Path) -> dict[str, Any]:
    """benchmark.json and table.md from the cells in ``out/cells``."""
    cells = [json.loads(p.read_text()) for p in sorted((out / "cells").glob("*.json"))]
    for cell in cells:
        cell.pop("records", None)
    levels = [lv for lv in TRAFFIC_LEVELS if any(c["level"] == lv for c in cells)]
    towns = list(dict.fromkeys(c["town"] for c in cells))
    by = {(c["town"], c["level"]): c for c in cells}
    lines = [f"NoCrash-style benchmark of `{subject}`: success per cell (no ending"
             " infraction, no red light run), then the driving score and infractions per km.",
             "", "| town | " + " | ".join(levels) + " |", "|---|" + "---|" * len(levels)]
    for town in towns:
        name = Path(town).name.split(".")[0]
        marks = [] if any(by[k]["traffic_lights"] for k in by if k[0] == town) else \
            ["no lights"]
        if not any(by[k].get("pedestrians", 0) for k in by if k[0] == town):
            marks.append("no pedestrians")
        mark = f" ({', '.join(marks)})" if marks else ""
        row = [f"{by[(town, lv)]['success_rate'] * 100:.0f} %, score"
               f" {by[(town, lv)]['driving_score']:.2f}, {by[(town, lv)]['collisions_per_km']:.2f}"
               f" coll/km, {by[(town, lv)]['red_lights_per_km']:.2f} red/km"
               if (town, lv) in by else "-" for lv in levels]
        lines.append(f"| {name}{mark} | " + " | ".join(row) + " |")
    table = "\n".join(lines) + "\n"
    report = {"subject": subject, "levels": TRAFFIC_LEVELS, "penalties": PENALTIES,
              "cells": cells}
    atomic_write_text(out / "benchmark.json", json.dumps(report, indent=2))
    atomic_write_text(out / "table.md", table)
    logger.info(table)
    return report


def training_town(subject: str) -> str:
    """The town a run trained on (for the default cells: that town and a new one)."""
    return "grid" if subject == "scripted" else RunDir(subject).load_config()["env"]["net"]
