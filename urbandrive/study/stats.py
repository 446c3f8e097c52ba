"""Confidence intervals, the one place: the mean and the 95 % half-width (Student t) of
a metric over seeds (:func:`mean_ci`), and of learning curves per episode
(:func:`mean_and_ci`)."""

from __future__ import annotations

import math

import numpy as np

T_95 = {1: 12.71, 2: 4.30, 3: 3.18, 4: 2.78, 5: 2.57, 6: 2.45, 7: 2.36, 8: 2.31, 9: 2.26}


def mean_ci(values: list[float]) -> tuple[float, float]:
    """Mean and 95% CI half-width (Student t; nan for a single value)."""
    data = np.array([v for v in values if v is not None and v == v], dtype=float)
    if len(data) == 0:
        return math.nan, math.nan
    if len(data) == 1:
        return float(data[0]), math.nan
    half = T_95.get(len(data) - 1, 1.96) * data.std(ddof=1) / math.sqrt(len(data))
    return float(data.mean()), float(half)


def mean_and_ci(curves: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-episode mean and 95% CI half-width (Student t) over the runs that reached it."""
    length = max(len(c) for c in curves)
    table = np.full((len(curves), length), np.nan)
    for i, curve in enumerate(curves):
        table[i, : len(curve)] = curve
    counts = np.sum(~np.isnan(table), axis=0)
    mean = np.nanmean(table, axis=0)
    std = np.nanstd(table, axis=0, ddof=1) if len(curves) > 1 else np.zeros(length)
    t = np.array([T_95.get(int(n) - 1, 1.96) if n > 1 else math.nan for n in counts])
    half = np.where(counts > 1, t * np.nan_to_num(std) / np.sqrt(np.maximum(counts, 1)), 0.0)
    return np.arange(1, length + 1), mean, half
