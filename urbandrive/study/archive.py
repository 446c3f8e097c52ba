"""The study's archive: each finished run's raw files in ``<results>/raw/<run>/``.

That folder is committed. It is what the report reads, and what lets a study span
sessions and machines: a run whose ``eval.json`` is archived is done.
"""

from __future__ import annotations

import functools
import json
import os
import shutil
from pathlib import Path

from urbandrive.io import atomic_write_text, file_sha256
from urbandrive.study.remote import RAW_FILES  # one list for the driver and the nodes


def is_archived(raw: Path) -> bool:
    return (raw / "eval.json").is_file()


def archive_run(run_dir: Path, raw: Path, extra: dict[str, str] | None = None) -> None:
    """Copy the run's :data:`RAW_FILES` (and write ``extra``: {file name: text}) to
    ``raw``, all at once (``eval.json`` appears there only with the rest)."""
    partial = raw.with_name(raw.name + ".partial")
    shutil.rmtree(partial, ignore_errors=True)
    partial.mkdir(parents=True)
    for name in RAW_FILES:
        if (run_dir / name).is_file():
            shutil.copy2(run_dir / name, partial / name)
    for name, text in (extra or {}).items():
        (partial / name).write_text(text)  # the folder appears only once complete
    shutil.rmtree(raw, ignore_errors=True)
    partial.rename(raw)


def replace_eval(run_dir: Path, raw: Path) -> None:
    """Replace the archived ``eval.json`` with the run's new one, atomically."""
    partial = raw / "eval.json.partial"
    shutil.copy2(run_dir / "eval.json", partial)
    os.replace(partial, raw / "eval.json")


def eval_is_current(raw: Path) -> bool:
    """Whether the archived evaluation reads as it would with today's metrics."""
    report = json.loads((raw / "eval.json").read_text())
    return all(summary_is_current(result["summary"].get("metrics_version", 0), net)
               for per_net in report.values() for net, result in per_net.items())


def summary_is_current(version: int, net: str) -> bool:
    """Whether a summary made with metrics ``version`` on ``net`` (a town name or path)
    reads as today's: the current version, or one of
    :data:`~urbandrive.metrics.SAME_WITHOUT_DEAD_ENDS` on a net without dead-end lanes."""
    from urbandrive.metrics import METRICS_VERSION, SAME_WITHOUT_DEAD_ENDS

    if version == METRICS_VERSION:
        return True
    return version in SAME_WITHOUT_DEAD_ENDS and not _has_dead_ends(net)


@functools.cache
def _has_dead_ends(net: str) -> bool:
    """True for a net with dead-end lanes, or one not on this machine (unknown)."""
    from urbandrive.sim.network import NetworkError, load_network

    try:
        return bool(load_network(net).dead_end_lanes)
    except (FileNotFoundError, NetworkError):
        return True


def archive_vae(vae: Path, results: Path) -> None:
    """Copy the VAE's training record (history CSV, loss and reconstruction PNGs) and its
    SHA-256 to ``<results>/vae/``; the checkpoint itself stays in the study's ``out``."""
    if not vae.is_file():
        return
    target = results / "vae"
    target.mkdir(parents=True, exist_ok=True)
    for suffix in (".history.csv", ".losses.png", ".recon.png"):
        source = vae.with_name(vae.stem + suffix)
        if source.is_file():
            shutil.copy2(source, target / f"vae{suffix}")
    atomic_write_text(target / "vae.sha256", file_sha256(vae) + "\n")
