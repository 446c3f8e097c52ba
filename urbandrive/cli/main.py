"""``urbandrive COMMAND [options]``: the console command of an installed urbandrive.

Each command is the same as its script or module: ``urbandrive train`` is ``python
train.py``, ``urbandrive evaluate`` is ``python evaluate.py``, ``urbandrive nets`` is
``python -m urbandrive.nets``, and so on.
"""

from __future__ import annotations

import sys

from urbandrive.cli import Subcommand, dispatch, run_cli

COMMANDS = {
    "train": Subcommand("train models: pipeline (default), collect, vae, agent, study",
                        "urbandrive.cli.train:main"),
    "evaluate": Subcommand("evaluate runs or the scripted driver; learning curves",
                           "urbandrive.cli.evaluate:main"),
    "nets": Subcommand("check a SUMO net, import an OSM file", "urbandrive.cli.nets:main"),
    "probe": Subcommand("linear probe of a VAE's latent", "urbandrive.cli.probe:main"),
    "bench": Subcommand("env, camera and agent throughput", "urbandrive.cli.bench:main"),
    "soak": Subcommand("a long run that watches memory and processes",
                       "urbandrive.cli.soak:main"),
    "render-demo": Subcommand("a contact sheet of a town's camera and bird's-eye frames",
                              "urbandrive.cli.render_demo:main"),
}


def main(argv: list[str] | None = None) -> int:
    return dispatch("urbandrive", COMMANDS, argv, description=__doc__)


def entry() -> None:
    """The ``[project.scripts]`` entry point."""
    sys.exit(run_cli(main))


if __name__ == "__main__":
    entry()
