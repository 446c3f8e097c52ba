"""Traffic lights as the camera and the bird's-eye view show them.

A signal-controlled stop line (``sim.network.SignalStops``) carries, at the kerb beside
it, a post with a lamp head lit in the lane's current state: red, yellow or green (dark
when the light is off). In the camera the post and the head are boxes like vehicles,
the head lifted to ``HEAD_BASE``; from above the stop line itself is drawn in the state's
colour. States come from the env each step (``LaneFollowEnv.signals_near``).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

SIGNAL_RED, SIGNAL_YELLOW, SIGNAL_GREEN, SIGNAL_OFF = 0, 1, 2, 3
LAMP = {SIGNAL_RED: (235, 30, 25), SIGNAL_YELLOW: (245, 190, 20),
        SIGNAL_GREEN: (40, 220, 70), SIGNAL_OFF: (45, 45, 45)}  # RGB
POST = (70, 70, 74)  # RGB
POST_SIZE = (0.15, 0.15, 2.6)  # [m] depth, width, height
HEAD_SIZE = (0.3, 0.4, 0.9)  # [m] depth, width, height of the lamp head
HEAD_BASE = 2.4  # [m] above the ground
STOP_LINE_WIDTH = 0.5  # [m] in the bird's-eye view


@dataclass(frozen=True)
class Signals:
    """Signals near the ego: posts (N, 3) x, y [m], yaw [rad]; stop lines (N, 4) x1, y1,
    x2, y2 [m]; states (N,) ``SIGNAL_*``."""

    poles: np.ndarray
    lines: np.ndarray
    states: np.ndarray

    def __len__(self) -> int:
        return len(self.states)


NO_SIGNALS = Signals(np.zeros((0, 3)), np.zeros((0, 4)), np.zeros(0, np.int8))


def signal_boxes(signals: Signals) -> tuple[np.ndarray, np.ndarray, list[tuple[int, ...]]]:
    """The camera's boxes for ``signals``: rows (x, y, yaw, length, width, height), their
    base heights [m] and RGB colours; a post then a head per signal."""
    boxes, bases, colours = [], [], []
    for (x, y, yaw), state in zip(signals.poles.tolist(), signals.states.tolist(),
                                  strict=True):
        boxes += [(x, y, yaw, *POST_SIZE), (x, y, yaw, *HEAD_SIZE)]
        bases += [0.0, HEAD_BASE]
        colours += [POST, LAMP[state]]
    return np.array(boxes, float).reshape(-1, 6), np.array(bases), colours


def draw_stop_lines(view: np.ndarray, world_to_view: np.ndarray, signals: Signals,
                    px_per_m: float) -> None:
    """Each stop line in its state's colour into a top-down ``view`` (in place);
    ``world_to_view`` is the 2x3 affine map from world metres to view pixels."""
    thickness = max(int(round(STOP_LINE_WIDTH * px_per_m)), 1)
    for (x1, y1, x2, y2), state in zip(signals.lines.tolist(), signals.states.tolist(),
                                       strict=True):
        a = world_to_view @ (x1, y1, 1.0)
        b = world_to_view @ (x2, y2, 1.0)
        cv2.line(view, (int(round(a[0])), int(round(a[1]))),
                 (int(round(b[0])), int(round(b[1]))), LAMP[state], thickness, cv2.LINE_AA)
