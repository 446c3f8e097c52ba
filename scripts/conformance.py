"""The conformance corpus: the scripted reference driver on every kind of net a user may
bring, in one multi-net evaluation.

    python scripts/conformance.py [--episodes 20] [--jobs 2] [--out results/conformance]
    python scripts/conformance.py --route --episodes 10 --out results/conformance_route

``--route`` plans a route in every episode (``route.enabled``) and the driver follows it:
the table adds off_route endings and the mean route completion.

The corpus (built into ``<cache>/conformance/``, reused when there):
  - the bundled towns as shipped, and rebuilt with netconvert's defaults (turnarounds);
  - procedural towns 2000-2019 (no study trains, validates or holds out on them),
    rebuilt with netconvert's defaults;
  - left-hand traffic: the bundled towns rebuilt for it, and procedural towns 2100-2102
    drawn left-hand and rebuilt with turnarounds;
  - nets without internal links: the bundled towns rebuilt so;
  - the six shipped real cities as published (Bad Hersfeld among them), and two of them
    rebuilt with netconvert's defaults.

It writes ``eval.json`` (every episode, from ``evaluate.py``), ``summary.json`` (per net:
success, infractions per km, endings) and ``table.md``. An interrupted run resumes
(``evaluate.py --out`` keeps finished nets).
"""

from __future__ import annotations

import argparse
import json
import time
from collections import Counter
from pathlib import Path

from urbandrive.cli.evaluate import main as evaluate_main
from urbandrive.io import atomic_write_text
from urbandrive.netbuild.variants import rebuild
from urbandrive.netgen import generate_town
from urbandrive.render.cache import cache_dir
from urbandrive.sim.network import bundled_towns, real_cities, resolve_net_path

PROCEDURAL = range(2000, 2020)
LEFTHAND_PROCEDURAL = range(2100, 2103)
REAL_REBUILT = ("bologna_pasubio", "hamburg_tavf")


def corpus(folder: Path) -> dict[str, tuple[str, str]]:
    """Net path -> (group, name), building what is not in ``folder`` yet."""
    nets: dict[str, tuple[str, str]] = {}

    def variant(source: Path, name: str, kind: str, group: str) -> None:
        out = folder / f"{name}_{kind}.net.xml"
        if not out.is_file():
            rebuild(source, out, kind)
        nets[str(out)] = (group, f"{name}_{kind}")

    for town in bundled_towns():
        nets[str(resolve_net_path(town))] = ("bundled", town)
        for kind, group in (("turnarounds", "bundled, turnarounds"),
                            ("lefthand", "left-hand"),
                            ("no_internal_links", "no internal links")):
            variant(resolve_net_path(town), town, kind, group)
    for seed in PROCEDURAL:
        variant(generate_town(seed), f"procedural_{seed}", "turnarounds",
                "procedural, turnarounds")
    for seed in LEFTHAND_PROCEDURAL:
        variant(generate_town(seed, {"lefthand": 1.0}), f"procedural_{seed}", "lefthand",
                "left-hand")
    for city in real_cities():
        nets[str(resolve_net_path(city))] = ("real", city)
    for city in REAL_REBUILT:
        variant(resolve_net_path(city), city, "turnarounds", "real, turnarounds")
    return nets


def summarise(report: dict, nets: dict[str, tuple[str, str]]) -> dict:
    """Per net and over the corpus: success, off_road / wrong_way per km, endings."""
    per_net, episodes = {}, 0
    successes = 0
    for net, result in next(iter(report.values())).items():
        group, name = nets[net]
        summary, runs = result["summary"], result["episodes"]
        endings = Counter(e["reason"] for e in runs)
        per_net[name] = {"group": group, "episodes": len(runs),
                         "success_rate": summary["success_rate"],
                         "route_completion": summary.get("route_completion_mean"),
                         "km": summary["total_km"],
                         "infractions_per_km": summary["infractions_per_km"],
                         "endings": dict(sorted(endings.items()))}
        episodes += len(runs)
        successes += sum(e["success"] for e in runs)
    worst = min(per_net.values(), key=lambda r: r["success_rate"])
    return {"episodes": episodes, "success_rate": successes / max(episodes, 1),
            "worst_net_success": worst["success_rate"],
            "nets_with_off_road_or_wrong_way": sorted(
                name for name, r in per_net.items()
                if r["infractions_per_km"]["off_road"] or r["infractions_per_km"]["wrong_way"]),
            "nets": per_net}


def table(summary: dict) -> str:
    routed = any(r.get("route_completion") is not None for r in summary["nets"].values())
    extra = " route completion |" if routed else ""
    lines = [f"Scripted reference driver on the conformance corpus: {summary['episodes']}"
             f" episodes, {summary['success_rate'] * 100:.1f} % success, worst net"
             f" {summary['worst_net_success'] * 100:.0f} %.", "",
             f"| net | group | success | off_road / km | wrong_way / km |{extra} endings |",
             "|---|---|---|---|---|" + ("---|" if routed else "") + "---|"]
    for name, r in summary["nets"].items():
        per_km = r["infractions_per_km"]
        endings = ", ".join(f"{k} {v}" for k, v in r["endings"].items())
        completion = f" {r['route_completion'] * 100:.0f} % |" if routed else ""
        lines.append(f"| {name} | {r['group']} | {r['success_rate'] * 100:.0f} % |"
                     f" {per_km['off_road']:.2f} | {per_km['wrong_way']:.2f} |{completion}"
                     f" {endings} |")
    return "\n".join(lines) + "\n"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--seed", type=int, default=1000)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--out", default="results/conformance")
    parser.add_argument("--route", action="store_true",
                        help="plan a route in every episode; the driver follows it")
    args = parser.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    nets = corpus(cache_dir() / "conformance")
    built = time.perf_counter() - start
    argv = ["--driver", "scripted", "--episodes", str(args.episodes), "--seed", str(args.seed),
            "--jobs", str(args.jobs), "--out", str(out / "eval.json")]
    if args.route:
        config = out / "route.yml"
        atomic_write_text(config, "route: {enabled: true}\n")
        argv += ["--config", str(config)]
    for net in nets:
        argv += ["--net", net]
    status = evaluate_main(argv)
    if status:
        return status
    summary = summarise(json.loads((out / "eval.json").read_text()), nets)
    summary["build_s"] = round(built, 1)
    summary["wall_s"] = round(time.perf_counter() - start, 1)
    atomic_write_text(out / "summary.json", json.dumps(summary, indent=2) + "\n")
    atomic_write_text(out / "table.md", table(summary))
    print(table(summary))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
