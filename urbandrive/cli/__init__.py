"""Command-line entry points behind train.py and evaluate.py."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable

from urbandrive.agents import WorkerDiedError
from urbandrive.sim.sumo import SimError


def traffic_arg(text: str) -> int | str:
    """argparse type of ``--traffic``: a whole number of vehicles, or "auto"."""
    if text == "auto":
        return text
    try:
        value = int(text)
    except ValueError:
        value = -1
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected a number of vehicles >= 0 or 'auto',"
                                         f" got {text!r}")
    return value


def run_cli(main: Callable[[list[str] | None], int], argv: list[str] | None = None) -> int:
    """Run ``main``; turn user-facing errors into one line on stderr and exit code 2."""
    try:
        return main(argv)
    except (FileNotFoundError, ValueError, SimError, PermissionError, WorkerDiedError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
