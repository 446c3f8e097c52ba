"""Domain randomisation of the camera, per episode and seeded (off by default).

At each reset :class:`CameraRandomizer` draws, from the env's ``np_random``: a colour
tint (a gain per RGB channel), brightness and contrast, and a small jitter of the
camera's pitch and mounting height; every frame then gets Gaussian sensor noise. The
settings are ``observation.randomize`` in the config. The tint acts on the whole
frame (road, grass and sky alike), which keeps the town raster shared and unchanged.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from urbandrive.render.camera import CameraSpec


class CameraRandomizer:
    """Draws an episode's camera variation and applies it to frames."""

    def __init__(self, settings: dict[str, Any]) -> None:
        self.settings = settings
        self.enabled = bool(settings["enabled"])
        self._gain = np.ones(3, np.float32)
        self._offset = 0.0

    def new_episode(self, rng: np.random.Generator, spec: CameraSpec) -> CameraSpec:
        """Draw this episode's variation; returns the jittered camera spec."""
        s = self.settings
        tint = rng.uniform(-s["tint"], s["tint"], 3)
        brightness = rng.uniform(-s["brightness"], s["brightness"])
        contrast = 1.0 + rng.uniform(-s["contrast"], s["contrast"])
        self._gain = ((1.0 + tint) * contrast).astype(np.float32)
        self._offset = float(255.0 * brightness + 128.0 * (1.0 - contrast))
        return dataclasses.replace(
            spec, pitch_deg=spec.pitch_deg + rng.uniform(-s["pitch_jitter_deg"],
                                                         s["pitch_jitter_deg"]),
            mount_height=max(spec.mount_height + rng.uniform(-s["height_jitter"],
                                                             s["height_jitter"]), 0.1))

    def apply(self, frame: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """The frame with this episode's tint, brightness and contrast, and fresh noise."""
        out = frame.astype(np.float32) * self._gain + self._offset
        if self.settings["noise_std"] > 0:
            out += rng.normal(0.0, self.settings["noise_std"], frame.shape).astype(np.float32)
        return np.clip(out, 0, 255).astype(np.uint8)
