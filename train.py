"""Train urbandrive models: see ``python train.py --help``."""

import sys

from urbandrive.cli import run_cli
from urbandrive.cli.train import main

if __name__ == "__main__":
    sys.exit(run_cli(main))
