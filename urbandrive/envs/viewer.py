"""The env's render viewer: the front view and a bird's-eye view side by side, 256 px
high, with a HUD line (what ``render_mode="rgb_array"`` gives)."""

from __future__ import annotations

import math
from typing import Any

import cv2
import numpy as np

from urbandrive.render.birdseye import BirdseyeView, TownRaster
from urbandrive.render.camera import CameraSpec, FrontCamera
from urbandrive.render.signals import Signals
from urbandrive.sim.ego import EgoState, VehicleLimits

VIEWER_SIZE = 256  # [px] each view's width and height
VIEWER_M_PER_PX = 0.2  # [m/px] the bird's-eye view's scale
VIEWER_REACH = math.hypot(VIEWER_SIZE, VIEWER_SIZE) * VIEWER_M_PER_PX  # [m] its corner
HUD_HEIGHT = 28  # [px]


class Viewer:
    """The two views of the ego's surroundings, drawn from the town raster."""

    def __init__(self, raster: TownRaster, camera: dict[str, Any],
                 limits: VehicleLimits) -> None:
        spec = CameraSpec.from_config({**camera, "width": VIEWER_SIZE, "height": VIEWER_SIZE})
        self.camera = FrontCamera(raster, spec)
        self.birdseye = BirdseyeView(raster, VIEWER_SIZE, VIEWER_SIZE, VIEWER_M_PER_PX, 0.7,
                                     limits.length, limits.width)

    def render(self, ego: EgoState, vehicles: tuple, signals: Signals,
               hud: str) -> np.ndarray:
        """(256 + HUD_HEIGHT, 512, 3) uint8: the views of ``vehicles`` (ids, boxes) and
        ``signals`` around ``ego``, and the ``hud`` text below them."""
        frame = np.concatenate([
            self.camera.render(ego.x, ego.y, ego.yaw, vehicles, signals),
            self.birdseye.render(ego.x, ego.y, ego.yaw, vehicles, signals)], axis=1)
        bar = np.full((HUD_HEIGHT, frame.shape[1], 3), 20, np.uint8)
        cv2.putText(bar, hud, (6, 19), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (235, 235, 235), 1,
                    cv2.LINE_AA)
        return np.concatenate([frame, bar], axis=0)


def hud_text(speed: float, action: tuple[float, float], reward: float,
             episode_return: float, distance: float) -> str:
    """The HUD line: speed [m/s, shown in km/h], the last action, the last reward, the
    episode's return and the distance driven [m]."""
    return (f"v {speed * 3.6:5.1f} km/h  steer {action[0]:+.2f}  "
            f"thr {action[1]:+.2f}  r {reward:+.2f}  "
            f"R {episode_return:7.1f}  {distance:6.0f} m")
