"""The study's archive: each finished run's raw files in ``<results>/raw/<run>/``.

That folder is committed. It is what the report reads, and what lets a study span
sessions and machines: a run whose ``eval.json`` is archived is done.
"""

from __future__ import annotations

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
    """Whether the archived evaluation was made with today's metrics."""
    from urbandrive.metrics import METRICS_VERSION

    report = json.loads((raw / "eval.json").read_text())
    return all(result["summary"].get("metrics_version") == METRICS_VERSION
               for per_net in report.values() for result in per_net.values())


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
