"""``python scripts/towns [build] [--verify] | plain | stats [NET ...]``, from the
repository root (``python -m scripts.towns`` too)."""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))  # so that scripts.towns imports

from urbandrive.cli import Parser, Subcommand, dispatch, run_cli

PROG = "python scripts/towns"


def build_main(argv: list[str]) -> int:
    """Rebuild every net, then verify (``--verify``: only verify)."""
    from scripts.towns.build import build
    from scripts.towns.verify import verify

    parser = Parser(prog=f"{PROG} build", description=COMMANDS["build"].help)
    parser.add_argument("--verify", action="store_true", help="only verify the existing nets")
    args = parser.parse_args(argv)
    if not args.verify:
        build()
    ok = verify()
    print("all checks passed" if ok else "SOME CHECKS FAILED")
    return 0 if ok else 1


def plain_main(argv: list[str]) -> int:
    from scripts.towns.plain import write_plain

    Parser(prog=f"{PROG} plain", description=COMMANDS["plain"].help).parse_args(argv)
    write_plain()
    return 0


def stats_main(argv: list[str]) -> int:
    from scripts.towns.stats import print_stats, write_stats

    parser = Parser(prog=f"{PROG} stats", description=COMMANDS["stats"].help)
    parser.add_argument("nets", nargs="*", metavar="NET",
                        help="nets to print the stats of (stats.json untouched)")
    args = parser.parse_args(argv)
    return print_stats(args.nets) if args.nets else write_stats()


COMMANDS = {
    "build": Subcommand("rebuild every bundled net from its sources, then verify", build_main),
    "plain": Subcommand("rewrite the curvy / arterial plain XML sources", plain_main),
    "stats": Subcommand("measure urbandrive/sumo_nets/*.net.xml into stats.json, or print"
                        " other nets' stats", stats_main),
}


def main(argv: list[str] | None = None) -> int:
    import scripts.towns as towns

    return dispatch(PROG, COMMANDS, argv, default="build", description=towns.__doc__ or "")


if __name__ == "__main__":
    sys.exit(run_cli(main))
