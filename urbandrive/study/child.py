"""The child processes of a study, a Ray task and a sweep trial, each on one run
directory (or one output file), without going through the CLI:

    python -m urbandrive.study.child train RUN_DIR
    python -m urbandrive.study.child evaluate RUN_DIR --spec SPEC.yml
    python -m urbandrive.study.child frames OUT.npz --spec SPEC.yml
    python -m urbandrive.study.child vae OUT.pt --spec SPEC.yml

``train`` trains (or resumes) the run its ``config.yml`` describes (:func:`train_agent`);
``evaluate`` evaluates it as the YAML file ``SPEC`` says (the fields of
:class:`~urbandrive.agents.matrix.EvalSpec` but ``runs``); ``frames`` records a study's
VAE frames (spec: ``towns``, ``frames``, ``seed``) and ``vae`` trains its VAE (spec:
``data``, ``options``: VAETrainConfig fields). Each is a process of its own because
libsumo runs one simulation per process. SIGINT or SIGTERM stops training at
the next episode with a checkpoint (exit code 130); a bad run or spec is one line on
stderr and exit code 2.
"""

from __future__ import annotations

import logging
import sys
import time
from pathlib import Path
from typing import Any

import yaml

from urbandrive.config import ConfigError, load_yaml_config
from urbandrive.console import error_boundary

logger = logging.getLogger(__name__)

CHILD = "urbandrive.study.child"  # the module a parent starts with python -m
STOPPED = 130  # the exit code of a training stopped by a signal


def child_command(action: str, run_dir: str | Path, spec: str | Path | None = None
                  ) -> list[str]:
    """The command line of a child doing ``action`` (train, evaluate, frames, vae) on
    ``run_dir`` (or the output file)."""
    return [sys.executable, "-m", CHILD, action, str(run_dir),
            *(["--spec", str(spec)] if spec is not None else [])]


def write_spec(path: Path, **fields: Any) -> Path:
    """Write a child's spec file (for ``evaluate``, :class:`EvalSpec` fields)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(yaml.safe_dump(fields, sort_keys=False))
    return path


def train(run_dir: str) -> int:
    from urbandrive.agents.run import RunDir
    from urbandrive.agents.train import train_agent

    start = time.perf_counter()
    state = train_agent(RunDir(run_dir))
    logger.info(f"trained {state['episodes']} episodes, {state['timesteps']} steps in"
                f" {time.perf_counter() - start:.0f} s; run directory {run_dir}")
    return 0


def evaluate(run_dir: str, spec_path: str) -> int:
    from urbandrive.agents.matrix import EvalSpec, evaluate_matrix
    from urbandrive.agents.run import RunDir

    fields = load_yaml_config(spec_path)
    if "runs" in fields:
        raise ConfigError(f"{spec_path}: an evaluation spec names no runs (the run is"
                          f" {run_dir})")
    RunDir(run_dir).load_config()  # a clear error for a folder that is no run
    return evaluate_matrix(EvalSpec.from_dict({**fields, "runs": [run_dir]}, spec_path))


def frames(out: str, spec_path: str) -> int:
    """A study's VAE frames: ``towns`` (names, paths, or procedural_A-B ranges), the named
    ones first, as ``train.py collect --net ... --procedural ...`` orders them."""
    from urbandrive.pipeline import collect
    from urbandrive.study.spec import expand_towns, procedural_range

    spec = load_yaml_config(spec_path)
    towns = list(spec["towns"])
    named = [town for town in towns if not procedural_range(town)]
    pools = expand_towns([town for town in towns if procedural_range(town)])
    collect(list(dict.fromkeys(named + pools)), int(spec["frames"]), int(spec["seed"]),
            Path(out))
    return 0


def vae(out: str, spec_path: str) -> int:
    """A VAE on the frame files ``data``, with the VAETrainConfig fields ``options``
    over the defaults."""
    from dataclasses import fields

    from urbandrive.pipeline import train_vae_file
    from urbandrive.vae.train import VAETrainConfig

    spec = load_yaml_config(spec_path)
    options = dict(spec.get("options") or {})
    known = {field.name: field.default for field in fields(VAETrainConfig)}
    unknown = sorted(set(options) - set(known))
    if unknown:
        raise ConfigError(f"{spec_path}: {unknown} are no VAE options; they are"
                          f" {', '.join(known)}")
    for key, value in options.items():  # 600 where a number of seconds is a float
        if isinstance(known[key], float) and isinstance(value, int):
            options[key] = float(value)
    train_vae_file([str(path) for path in spec["data"]], Path(out),
                   VAETrainConfig(**options))
    return 0


ACTIONS = {"evaluate": evaluate, "frames": frames, "vae": vae}  # those that take --spec
USAGE = ("usage: python -m urbandrive.study.child train RUN_DIR\n"
         "       python -m urbandrive.study.child evaluate|frames|vae PATH --spec SPEC.yml")


def main(argv: list[str]) -> int:
    """The child's work, with its exit code: 0 done, 1 a pair of the evaluation failed,
    2 bad input, 130 stopped by a signal (after its checkpoint); the same error boundary
    as the CLIs' (:func:`urbandrive.console.error_boundary`)."""
    return error_boundary(lambda: _dispatch(argv))


def _dispatch(argv: list[str]) -> int:
    if len(argv) == 2 and argv[0] == "train":
        return train(argv[1])
    if len(argv) == 4 and argv[0] in ACTIONS and argv[2] == "--spec":
        return ACTIONS[argv[0]](argv[1], argv[3])
    print(USAGE, file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
