"""Where committed results live: ``results/`` at the repository root.

Raw results (study archives, reports, benchmark files, logs) once lived under ``docs/``;
studies, sweeps and archived run configs written then still name those paths.
:func:`results_path` maps such a path, when it does not exist, to its place under
``results/``, so that old configs and archives load and nothing is written into
``docs/``.
"""

from __future__ import annotations

from pathlib import Path

RESULTS = "results"  # the committed results' folder, at the repository root
MOVED = {  # (old folder under docs/) -> its home now
    ("docs", "results"): (RESULTS,),
    ("docs", "bench"): (RESULTS, "bench"),
    ("docs", "default_run"): (RESULTS, "pipeline"),
    ("docs", "soak"): (RESULTS, "soak"),
    ("docs", "vae"): (RESULTS, "vae"),
    ("docs", "dev"): (RESULTS, "dev"),
}


def results_path(path: str | Path) -> Path:
    """``path``; or, where it does not exist and lies in one of the old folders under
    ``docs/`` (:data:`MOVED`), the same path under ``results/``."""
    path = Path(path)
    if path.exists():
        return path
    parts = path.parts
    for i in range(len(parts) - 1):
        home = MOVED.get((parts[i], parts[i + 1]))
        if home is not None:
            return Path(*parts[:i], *home, *parts[i + 2:])
    return path
