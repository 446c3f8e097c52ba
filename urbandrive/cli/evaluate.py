"""``python evaluate.py``: evaluate runs headless and report metrics.

  python evaluate.py runs/NAME [runs/OTHER ...] [--net PATH ...] --episodes 20 --seed 1000
                     [--video out.mp4] [--out eval.json] [--csv matrix.csv] [--jobs N]
  python evaluate.py --pretrained generalist --net ANY.net.xml   a shipped agent, any town
  python evaluate.py --driver scripted --net grid          the scripted reference driver
  python evaluate.py curves runs/A* runs/B* --out curves.png   learning curves

(also ``urbandrive evaluate ...``)

Several runs x several nets are evaluated in parallel processes (one SUMO each) and
reported as one matrix (urbandrive/agents/matrix.py). With ``--out``, each finished run x
net pair is kept in ``<out>.parts/`` until the whole report is written, so an interrupted
evaluation (Ctrl-C, a study stopped at the end of a session) resumes where it stopped: a
pair is reused only for the same model file, episodes, seed, traffic and metrics version.
Model zips are pickles: evaluate only runs you trust.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from urbandrive.agents.matrix import EvalSpec, evaluate_matrix
from urbandrive.agents.run import RunDir
from urbandrive.cli import (
    Parser,
    Subcommand,
    any_int,
    dispatch,
    positive_int,
    run_cli,
    traffic_arg,
)
from urbandrive.errors import ConfigError


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(prog="evaluate.py", description=__doc__,
                    formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("runs", nargs="*", help="run directories made by 'train.py agent'")
    parser.add_argument("--pretrained", action="append", default=[], metavar="NAME",
                        help="a trained agent shipped with urbandrive (e.g. generalist);"
                             " repeatable, beside or instead of run directories")
    parser.add_argument("--driver", choices=["scripted"],
                        help="evaluate the scripted driver instead of runs")
    parser.add_argument("--net", action="append",
                        help="town name or net path; repeatable (default: each run's own)")
    parser.add_argument("--episodes", type=positive_int, default=EvalSpec.default("episodes"))
    parser.add_argument("--seed", type=any_int, default=EvalSpec.default("seed"))
    parser.add_argument("--config", help="YAML env overrides (scripted driver only)")
    parser.add_argument("--traffic", type=traffic_arg, metavar="N",
                        help="background SUMO vehicles: a number, 'auto' for the town's"
                             " default density, or a level (empty, regular, dense);"
                             " default: as the run was trained")
    parser.add_argument("--trust-pickles", action="store_true",
                        help="load the model zips' pickled fields as they are (only for"
                             " runs you trust); by default they are rebuilt from config")
    parser.add_argument("--video", help="write an MP4 (or .gif) of the episodes (one job only)")
    parser.add_argument("--out", help="write eval.json here")
    parser.add_argument("--csv", help="write the run x net matrix as CSV here")
    parser.add_argument("--jobs", type=positive_int, default=EvalSpec.default("jobs"),
                        help="parallel processes for several runs/nets")
    return parser


def curves_parser() -> argparse.ArgumentParser:
    parser = Parser(prog="evaluate.py curves", description=COMMANDS["curves"].help)
    parser.add_argument("runs", nargs="+")
    parser.add_argument("--out", required=True, help="PNG path")
    parser.add_argument("--window", type=positive_int, default=1, help="moving-average window")
    return parser


def main(argv: list[str] | None = None) -> int:
    return dispatch("evaluate.py", COMMANDS, argv, default="episodes", description=__doc__,
                    default_takes_words=True)


def curves_main(argv: list[str]) -> int:
    from urbandrive.agents.curves import plot_curves

    args = curves_parser().parse_args(argv)
    groups = plot_curves(args.runs, args.out, args.window)
    print(f"wrote {args.out}: " + ", ".join(f"{k} ({n} runs)" for k, n in groups.items()))
    return 0


def episodes_main(argv: list[str]) -> int:
    return evaluate_matrix(EvalSpec.from_dict(vars(build_parser().parse_args(argv))))


def benchmark_main(argv: list[str]) -> int:
    from urbandrive.agents.benchmark import run_benchmark, training_town
    from urbandrive.agents.shield import RULES as SHIELD_RULES
    from urbandrive.agents.shield import BrakeShield
    from urbandrive.config import (
        DEFAULT_CONFIG,
        TRAFFIC_LEVELS,
        load_yaml_config,
        overlay,
        traffic_level,
    )

    parser = Parser(prog="evaluate.py benchmark", description=COMMANDS["benchmark"].help)
    parser.add_argument("subject", help="a run folder, or 'scripted' for the scripted driver")
    parser.add_argument("--out", required=True, help="folder for the cells and the table")
    parser.add_argument("--net", action="append",
                        help="towns (default: the training town and a new one)")
    parser.add_argument("--traffic", action="append", choices=list(TRAFFIC_LEVELS),
                        help="levels (default: all)")
    parser.add_argument("--episodes", type=positive_int, default=25, help="per cell")
    parser.add_argument("--seed", type=any_int, default=1000)
    parser.add_argument("--config", help="YAML env overrides for every cell (e.g. a route:"
                        " 'route: {enabled: true}'), over the subject's own settings")
    parser.add_argument("--no-pedestrians", action="store_true",
                        help="levels without their pedestrians (vehicles only)")
    parser.add_argument("--shield", nargs="?", const="brake", default=None,
                        choices=list(SHIELD_RULES), metavar="RULES",
                        help="a privileged student with the emergency-brake shield on its"
                             " throttle: brake (the lead vehicle and red lights; the"
                             " default), brake_yield (also giving way), brake_path (also what is on"
                             " the driving line) or brake_hold (brake_path, and no creeping"
                             " while standing close behind) (urbandrive/agents/shield.py)")
    args = parser.parse_args(argv)
    overrides = load_yaml_config(args.config) if args.config else None
    overlay(DEFAULT_CONFIG, overrides)  # an unknown key: a clear error before any cell
    if args.subject != "scripted":
        config = RunDir(args.subject).load_config()  # a clear error for a folder that is no run
        if args.shield:  # and a clear error for a student it cannot shield
            BrakeShield.for_env_config(config["env"], args.shield)
    elif args.shield:
        raise ConfigError("--shield is for a run's student; the scripted driver brakes itself")
    levels = args.traffic or list(TRAFFIC_LEVELS)
    for level in levels:
        traffic_level(level)
    own = training_town(args.subject)
    towns = args.net or list(dict.fromkeys([own, "organic" if own != "organic" else "grid"]))
    run_benchmark(args.subject, towns, levels, args.episodes, args.seed, Path(args.out),
                  overrides, pedestrians=not args.no_pedestrians, shield=args.shield or False)
    return 0


COMMANDS = {
    "episodes": Subcommand("evaluate run folders, or --driver scripted, on nets", episodes_main),
    "benchmark": Subcommand("a NoCrash-style benchmark: success per town and traffic level"
                            " (empty, regular, dense), resumable cell by cell",
                            benchmark_main),
    "curves": Subcommand("learning curves from episodes.csv: return against episode, mean and"
                         " 95 % CI across seeds", curves_main),
}


if __name__ == "__main__":
    sys.exit(run_cli(main))
