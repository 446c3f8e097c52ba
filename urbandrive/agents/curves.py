"""Learning curves from runs' ``episodes.csv``: return against episode, the mean (thick),
each seed (thin) and a 95% confidence band across seeds, one colour per agent."""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import numpy as np

from urbandrive.agents.run import RunDir
from urbandrive.errors import RunDirError
from urbandrive.study.stats import mean_and_ci


def agent_label(run: RunDir) -> str:
    """"SAC latent grid", with " online VAE" for the ablation's runs."""
    config = run.load_config()
    online = " online VAE" if config.get("online_vae") else ""
    return (f"{config['algo'].upper()} {config['obs']}{online}"
            f" {Path(str(config['env']['net'])).stem}")


def returns(run: RunDir, window: int = 1) -> np.ndarray:
    """Episode returns, optionally smoothed by a trailing moving average."""
    values = np.array([float(row["return"]) for row in run.episodes()])
    if window > 1 and len(values):
        kernel = np.ones(window)
        sums = np.convolve(values, kernel)[: len(values)]
        counts = np.convolve(np.ones_like(values), kernel)[: len(values)]
        values = sums / counts
    return values


def plot_curves(run_paths: list[str], out: str | Path, window: int = 1,
                labels: dict[str, str] | None = None) -> dict[str, int]:
    """Write the PNG; returns the number of runs per agent label. Runs are grouped by
    ``labels[path]`` where given (a study's agent names), else by :func:`agent_label`."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot as plt

    groups: dict[str, list[np.ndarray]] = defaultdict(list)
    for path in run_paths:
        run = RunDir(path)
        curve = returns(run, window)
        if len(curve) == 0:
            raise RunDirError(f"{path} has no finished episodes in episodes.csv yet")
        label = (labels or {}).get(path) or agent_label(run)
        groups[label].append(curve)
    fig, axis = plt.subplots(figsize=(7, 4))
    for colour, (label, curves) in enumerate(sorted(groups.items())):
        episodes, mean, half = mean_and_ci(curves)
        axis.plot(episodes, mean, color=f"C{colour}", label=f"{label} (n={len(curves)})")
        axis.fill_between(episodes, mean - half, mean + half, color=f"C{colour}", alpha=0.15)
        for curve in curves if len(curves) > 1 else ():  # each seed, thin
            axis.plot(np.arange(1, len(curve) + 1), curve, color=f"C{colour}", alpha=0.5,
                      linewidth=0.6)
    axis.set_xlabel("training episode")
    axis.set_ylabel("episode return (m driven well)")
    axis.legend(fontsize=8)
    axis.grid(alpha=0.3)
    fig.tight_layout()
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return {label: len(curves) for label, curves in groups.items()}
