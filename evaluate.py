"""Evaluate drivers and agents: see ``python evaluate.py --help``."""

import sys

from urbandrive.cli import run_cli
from urbandrive.cli.evaluate import main

if __name__ == "__main__":
    sys.exit(run_cli(main))
