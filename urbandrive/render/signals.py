"""Traffic lights as the camera and the bird's-eye view show them.

A signal-controlled stop line (``sim.network.SignalStops``) has a lamp head lit in its
lane's current state, red, yellow or green (dark when the light is off), on a post at
the kerb of its edge: one post per edge, its heads stacked from the kerb lane up. In
the camera the post and the heads are uprights facing the lens, the heads from
``HEAD_BASE`` up, lit towards their lane's traffic; from above the stop line itself is drawn in
the state's colour. States come from the env each step (``LaneFollowEnv.signals_near``).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from urbandrive.render.vehicles import NEAR, VehiclePainter

SHIFT = 4  # sub-pixel bits for cv2 polygon filling
SIGNAL_RED, SIGNAL_YELLOW, SIGNAL_GREEN, SIGNAL_OFF = 0, 1, 2, 3
LAMP = {SIGNAL_RED: (235, 30, 25), SIGNAL_YELLOW: (245, 190, 20),
        SIGNAL_GREEN: (40, 220, 70), SIGNAL_OFF: (45, 45, 45)}  # RGB
POST = (70, 70, 74)  # RGB
LAMP_TABLE = np.array([LAMP[code] for code in range(4)], np.float64)  # by SIGNAL_* code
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
                 lens: np.ndarray, signals: Signals) -> None:
    """Posts and lamp heads into a camera ``frame`` (in place), as flat uprights facing the
    lens (at a roadside post's size the box's sides are a pixel or two), farthest first.
    A head is drawn lit only from the side its lane comes from, dark from behind; an
    upright under half a pixel high is left out."""
    forward = np.array([-world_to_camera[0, 1], world_to_camera[0, 0]])
    poles = signals.poles
    dx, dy = poles[:, 0] - lens[0], poles[:, 1] - lens[1]
    ahead = dx * forward[0] + dy * forward[1]
    side = np.abs(dx * forward[1] - dy * forward[0])
    distance = np.hypot(dx, dy)
    shown = ((ahead > NEAR) & (side < ahead * painter.half_fov_tan + 1.0)
             & (distance < painter.fade_start + painter.fade_span))
    if not shown.any():
        return
    poles, ahead, distance = poles[shown], ahead[shown], distance[shown]
    states = signals.states[shown].astype(int)
    facing = np.cos(poles[:, 2]) * dx[shown] + np.sin(poles[:, 2]) * dy[shown] > 0
    level, heads = poles[:, 3], poles[:, 4]
    focal = painter.k[0, 0]
    post_height = HEAD_BASE + (heads - 1) * HEAD_STEP
    posts = (level == 0) & (focal * post_height / ahead >= 1.0)
    lamps = focal * HEAD_SIZE[2] / ahead >= 0.5
    colours = np.where(facing[:, None], LAMP_TABLE[states], POST)
    centres = np.concatenate([
        np.column_stack([poles[posts, :2], post_height[posts] / 2]),
        np.column_stack([poles[lamps, :2], HEAD_BASE + level[lamps] * HEAD_STEP
                         + HEAD_SIZE[2] / 2])])
    half = np.concatenate([
        np.column_stack([np.full(posts.sum(), POST_SIZE[1] / 2), post_height[posts] / 2]),
        np.tile((HEAD_SIZE[1] / 2, HEAD_SIZE[2] / 2), (lamps.sum(), 1))])
    paint = np.concatenate([np.tile(POST, (posts.sum(), 1)), colours[lamps]])
    dist = np.concatenate([distance[posts] + 0.01, distance[lamps]])  # posts behind heads
    if not len(dist):
        return
    right = np.array([forward[1], -forward[0], 0.0])
    up = np.array([0.0, 0.0, 1.0])
    w, h = half[:, :1] * right, half[:, 1:] * up
    corners = np.stack([centres - w - h, centres + w - h, centres + w + h, centres - w + h],
                       axis=1)  # (P, 4, 3) world [m]
    camera = corners @ world_to_camera[:, :3].T + world_to_camera[:, 3]
    pixels = camera @ painter.k.T
    uv = np.round(pixels[..., :2] / np.maximum(pixels[..., 2:3], 1e-6) * (1 << SHIFT))
    fade = np.clip((dist - painter.fade_start) / painter.fade_span, 0.0, 1.0)[:, None]
    shades = (1 - fade) * paint + fade * painter.haze
    valid = (camera[..., 2] >= NEAR).all(axis=1)
    for n in np.argsort(-dist, kind="stable"):
        if valid[n]:
            cv2.fillConvexPoly(frame, uv[n].astype(np.int32), shades[n].tolist(),
                               cv2.LINE_AA, SHIFT)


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
