"""Episode metrics: return, distance, infractions per km, lane-centre error, success."""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from urbandrive.config import INFRACTIONS

METRICS_VERSION = 5  # in every summary. 1: success = time limit without infraction; 2: also
# 100 m of progress along SUMO's lane (fooled: SUMO maps a circling ego onto whichever lane
# fits its heading); 3: also 100 m of distinct road covered (info["road_covered"]);
# 4: an episode may also end truncated by arriving at the end of a dead-end lane ("arrived",
# counted in "arrivals"), a success with the road covered (the bundled towns have none);
# 5: a lane whose edge's only ways on are turnarounds is a dead end too, an arrival is a
# success whatever road it covered, episodes do not start on dead-end or turnaround-only
# lanes, a footprint off the road only by a seam of the drivable area (its corners on
# the road, the rest under 10 cm wide) is on the road, and waiting at red is never stuck

# Earlier versions that differ from today's only at dead ends (arrivals, spawns beside
# them): on a net with no dead-end lane their episodes are the same, so their summaries
# there are current (see urbandrive.study.archive.summary_is_current).
SAME_WITHOUT_DEAD_ENDS = frozenset({3, 4})


@dataclass
class EpisodeRecord:
    """One finished episode."""

    episode_return: float
    length: int  # [steps]
    distance: float  # [m]
    mean_speed: float  # [m/s]
    reason: str  # an infraction name, "time_limit" or "arrived"
    lateral_rmse: float  # [m] lane-centre error
    wall_time: float  # [s]
    red_lights: int = 0  # junctions entered on red (counted, ends the episode only if set)
    road_covered: float = math.nan  # [m] distinct road the ego was on (info["road_covered"])
    success: bool = False  # the env's verdict: time limit, no infraction, enough road covered
    route_completion: float = math.nan  # of route.length driven along the route (routes on)

    def as_row(self) -> dict[str, Any]:
        return asdict(self)


@dataclass
class EpisodeTracker:
    """Feed it each step's ``info``; it returns an :class:`EpisodeRecord` at the end."""

    _return: float = 0.0
    _steps: int = 0
    _speed_sum: float = 0.0
    _lateral_sq: float = 0.0
    _start: float = field(default_factory=time.perf_counter)

    def reset(self) -> None:
        self.__init__()

    def update(self, reward: float, terminated: bool, truncated: bool,
               info: dict[str, Any]) -> EpisodeRecord | None:
        self._return += float(reward)
        self._steps += 1
        self._speed_sum += abs(info["speed"])
        offset = info["lateral_offset"]
        self._lateral_sq += offset * offset if math.isfinite(offset) else 0.0
        if not (terminated or truncated):
            return None
        record = EpisodeRecord(
            episode_return=self._return, length=self._steps, distance=info["distance"],
            mean_speed=self._speed_sum / self._steps,
            reason=info.get("reason") or ("time_limit" if truncated else "unknown"),
            lateral_rmse=math.sqrt(self._lateral_sq / self._steps),
            wall_time=time.perf_counter() - self._start,
            red_lights=int(info.get("red_lights", 0)),
            road_covered=float(info.get("road_covered", math.nan)),
            success=bool(info.get("success", False)),
            route_completion=float(info.get("route", {}).get("completion", math.nan)))
        self.reset()
        return record


def summarize(records: list[EpisodeRecord]) -> dict[str, Any]:
    """Aggregate metrics over episodes, as written to ``eval.json``."""
    if not records:
        raise ValueError("no episodes to summarize")
    returns = np.array([r.episode_return for r in records])
    km = sum(r.distance for r in records) / 1000.0
    counts = {name: sum(r.reason == name for r in records) for name in INFRACTIONS}
    counts["red_light"] = sum(r.red_lights for r in records)  # every pass, ending or not
    return {
        "metrics_version": METRICS_VERSION,
        "episodes": len(records),
        "return_mean": float(returns.mean()),
        "return_std": float(returns.std()),
        "success_rate": float(np.mean([r.success for r in records])),
        "distance_mean": float(np.mean([r.distance for r in records])),  # [m]
        "road_covered_mean": float(np.mean([r.road_covered for r in records])),  # [m]
        "total_km": km,
        "infractions_per_km": {name: (n / km if km > 0 else math.nan)
                               for name, n in counts.items()},
        "infraction_counts": counts,
        "arrivals": sum(r.reason == "arrived" for r in records),
        "lateral_rmse": float(np.sqrt(np.mean([r.lateral_rmse ** 2 for r in records]))),
        "mean_speed": float(np.mean([r.mean_speed for r in records])),  # [m/s]
        **_route_summary(records),
    }


def _route_summary(records: list[EpisodeRecord]) -> dict[str, float]:
    """The mean route completion, where the episodes followed a route (else nothing)."""
    completions = [r.route_completion for r in records if math.isfinite(r.route_completion)]
    return {"route_completion_mean": float(np.mean(completions))} if completions else {}


def format_summary(summary: dict[str, Any]) -> str:
    """A small plain-text table of :func:`summarize`'s output."""
    infractions = ", ".join(f"{name} {value:.2f}"
                            for name, value in summary["infractions_per_km"].items()
                            if summary["infraction_counts"][name]) or "none"
    lines = [
        f"episodes            {summary['episodes']}",
        f"return              {summary['return_mean']:.1f} +- {summary['return_std']:.1f}",
        f"success rate        {summary['success_rate'] * 100:.0f} %",
        f"distance / episode  {summary['distance_mean']:.0f} m  ({summary['total_km']:.2f} km)",
        f"road covered        {summary['road_covered_mean']:.0f} m / episode (distinct)",
        f"lane-centre RMSE    {summary['lateral_rmse']:.2f} m",
        f"mean speed          {summary['mean_speed'] * 3.6:.1f} km/h",
        *([f"route completion    {summary['route_completion_mean'] * 100:.0f} %"]
          if "route_completion_mean" in summary else []),
        f"infractions / km    {infractions}",
    ]
    return "\n".join(lines)
