"""Optional timing of the env's step parts, for the throughput bench: the env times
each part through its timer, a no-op until :meth:`LaneFollowEnv.time_parts` sets one."""

from __future__ import annotations

import time

STEP_PARTS = ("sumo", "checks", "observe")  # what a StepTimer measures


class _NoPart:
    """A part that times nothing."""

    __slots__ = ()

    def __enter__(self) -> None:
        return None

    def __exit__(self, *exc) -> None:
        return None


class _Part:
    """A part that adds the wall time of each ``with`` block to ``seconds[name]``."""

    __slots__ = ("name", "seconds", "start")

    def __init__(self, seconds: dict[str, float], name: str) -> None:
        self.seconds, self.name, self.start = seconds, name, 0.0

    def __enter__(self) -> None:
        self.start = time.perf_counter()

    def __exit__(self, *exc) -> None:
        self.seconds[self.name] += time.perf_counter() - self.start


class NoTimer:
    """The default: every part is a no-op ``with`` block."""

    _PART = _NoPart()

    def part(self, name: str) -> _NoPart | _Part:
        return self._PART


class StepTimer(NoTimer):
    """Accumulates the seconds of each of :data:`STEP_PARTS` in :attr:`seconds`."""

    def __init__(self) -> None:
        self.seconds = dict.fromkeys(STEP_PARTS, 0.0)  # [s]
        self._parts = {name: _Part(self.seconds, name) for name in STEP_PARTS}

    def part(self, name: str) -> _Part:
        return self._parts[name]


NO_TIMER = NoTimer()
