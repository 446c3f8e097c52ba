"""Traffic lights as the camera and the bird's-eye view show them.

A signal-controlled stop line (``sim.network.SignalStops``) has a lamp head lit in its
lane's current state, red, yellow or green (dark when the light is off), on a post at
the kerb of its edge: one post per edge, its heads stacked from the kerb lane up. In
the camera the post and the heads are uprights facing the lens, the heads from
``HEAD_BASE`` up, lit towards their lane's traffic; from above the stop line itself is drawn in
the state's colour. States come from the env each step (``LaneFollowEnv.signals_near``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from operator import itemgetter

import cv2
import numpy as np

from urbandrive.render.vehicles import NEAR, VehiclePainter

SHIFT = 4  # sub-pixel bits for cv2 polygon filling
SIGNAL_RED, SIGNAL_YELLOW, SIGNAL_GREEN, SIGNAL_OFF = 0, 1, 2, 3
LAMP = {SIGNAL_RED: (235, 30, 25), SIGNAL_YELLOW: (245, 190, 20),
        SIGNAL_GREEN: (40, 220, 70), SIGNAL_OFF: (45, 45, 45)}  # RGB
POST = (70, 70, 74)  # RGB
POST_SIZE = (0.15, 0.15, 2.6)  # [m] depth, width, height
HEAD_SIZE = (0.3, 0.4, 0.9)  # [m] depth, width, height of the lamp head
HEAD_BASE = 2.4  # [m] above the ground, the lowest head
HEAD_STEP = 1.0  # [m] between the heads of one post
STOP_LINE_WIDTH = 0.5  # [m] in the bird's-eye view


@dataclass(frozen=True)
class Signals:
    """Signals near the ego, a row per lane: posts (N, 5) x, y [m], yaw [rad], level,
    heads (see ``sim.network.SignalStops``); stop lines (N, 4) x1, y1, x2, y2 [m]; states
    (N,) ``SIGNAL_*``."""

    poles: np.ndarray
    lines: np.ndarray
    states: np.ndarray

    def __len__(self) -> int:
        return len(self.states)


NO_SIGNALS = Signals(np.zeros((0, 5)), np.zeros((0, 4)), np.zeros(0, np.int8))


def draw_signals(frame: np.ndarray, painter: VehiclePainter, world_to_camera: np.ndarray,
                 lens: np.ndarray, signals: Signals,
                 palette: dict[str | int, int] | None = None) -> None:
    """Posts and lamp heads into a camera ``frame`` (in place), as flat uprights facing the
    lens (at a roadside post's size the box's sides are a pixel or two), farthest first.
    A head is drawn lit only from the side its lane comes from, dark from behind; an
    upright under half a pixel high is left out. The few signals near the ego are
    projected one by one in plain floats: numpy's per-call cost exceeds their arithmetic.
    ``palette`` (the semantic pass): each upright filled with the value of its kind
    ("post", "dark" for a head seen from behind, or its ``SIGNAL_*`` state), without
    haze or anti-aliasing."""
    forward = (-float(world_to_camera[0, 1]), float(world_to_camera[0, 0]))  # lens heading
    uprights = _uprights(signals, painter, forward, (float(lens[0]), float(lens[1])),
                         kinds=palette is not None)
    if not uprights:
        return
    projection = painter.k @ world_to_camera  # (3, 4) world [m] -> homogeneous pixels
    r0, r1, r2 = (projection[:, 0] * forward[1] - projection[:, 1] * forward[0]).tolist()
    (a0, b0, c0, d0), (a1, b1, c1, d1), (a2, b2, c2, d2) = projection.tolist()
    scale = float(1 << SHIFT)
    haze, fade_start, fade_span = painter.haze.tolist(), painter.fade_start, painter.fade_span
    for dist, (x, y, z), half_w, half_h, paint in sorted(uprights, key=itemgetter(0),
                                                          reverse=True):  # farthest first
        u0, v0, w0 = a0 * x + b0 * y + d0, a1 * x + b1 * y + d1, a2 * x + b2 * y + d2
        low, high = z - half_h, z + half_h  # [m] the upright's bottom and top
        w_low, w_high = w0 + low * c2, w0 + high * c2  # its width adds r2 ~ 0 (level)
        if min(w_low, w_high) - abs(half_w * r2) < NEAR:
            continue
        corners = [(round((u0 + sw * r0 + h * c0) / w * scale),
                    round((v0 + sw * r1 + h * c1) / w * scale))
                   for sw, h, w in ((-half_w, low, w_low - half_w * r2),
                                    (half_w, low, w_low + half_w * r2),
                                    (half_w, high, w_high + half_w * r2),
                                    (-half_w, high, w_high - half_w * r2))]
        if palette is not None:
            value = palette[paint]
            cv2.fillConvexPoly(frame, np.array(corners, np.int32), (value, value, value),
                               cv2.LINE_8, SHIFT)
            continue
        fade = min(max((dist - fade_start) / fade_span, 0.0), 1.0)
        shade = [(1 - fade) * lit + fade * far for lit, far in zip(paint, haze, strict=True)]
        cv2.fillConvexPoly(frame, np.array(corners, np.int32), shade, cv2.LINE_AA, SHIFT)


def _uprights(signals: Signals, painter: VehiclePainter, forward: tuple[float, float],
              lens: tuple[float, float], kinds: bool = False) -> list:
    """(distance [m], centre (x, y, z) [m], half width and half height [m], RGB) of each
    post and lamp head in view; posts first, each a centimetre behind its heads.
    ``kinds``: the kind ("post", "dark" or the state) in place of the RGB."""
    focal, half_fov_tan = float(painter.k[0, 0]), painter.half_fov_tan
    reach = painter.fade_start + painter.fade_span
    posts, lamps = [], []
    for (x, y, yaw, level, heads), state in zip(signals.poles.tolist(),
                                                signals.states.tolist(), strict=True):
        dx, dy = x - lens[0], y - lens[1]
        along = dx * forward[0] + dy * forward[1]
        dist = math.hypot(dx, dy)
        if (along <= NEAR or abs(dx * forward[1] - dy * forward[0])
                >= along * half_fov_tan + 1.0 or dist >= reach):
            continue
        post_height = HEAD_BASE + (heads - 1) * HEAD_STEP
        if level == 0 and focal * post_height / along >= 1.0:
            posts.append((dist + 0.01, (x, y, post_height / 2), POST_SIZE[1] / 2,
                          post_height / 2, "post" if kinds else POST))
        if focal * HEAD_SIZE[2] / along >= 0.5:
            facing = math.cos(yaw) * dx + math.sin(yaw) * dy > 0
            lamps.append((dist, (x, y, HEAD_BASE + level * HEAD_STEP + HEAD_SIZE[2] / 2),
                          HEAD_SIZE[1] / 2, HEAD_SIZE[2] / 2,
                          (state if facing else "dark") if kinds else
                          (LAMP[state] if facing else POST)))
    return posts + lamps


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
