"""The front camera's frame resampled onto the flat ground ahead of the car (an inverse
perspective mapping, as lane detectors use): a top-down view in which the lane's
markings run along the columns, their column telling the lateral offset and their slant
the heading, the same at every distance.

The camera's own ground homography (:meth:`urbandrive.render.camera.CameraSpec.ground_to_image`)
gives, for each ground point of the view, the frame pixel it is sampled from (bilinear,
``torch.nn.functional.grid_sample``); points the camera does not see are 0. The view
covers ``AHEAD`` metres in front of the vehicle centre (its top row the farthest) and
``LATERAL`` metres either side (its left column the leftmost). It is exact for the
camera it is built for; under camera randomisation it is the nominal camera's view.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from urbandrive.render.camera import CameraSpec

AHEAD = (2.0, 14.0)  # [m] the view's nearest and farthest row, from the vehicle centre
LATERAL = 6.0  # [m] the view's half width
SIZE = 64  # [px] the view's rows and columns


def ground_grid(spec: CameraSpec, ahead: tuple[float, float] = AHEAD,
                lateral: float = LATERAL, size: int = SIZE) -> np.ndarray:
    """(size, size, 2) float32: for each view pixel, the frame position it samples, as
    ``grid_sample`` coordinates (x = column, y = row, both in [-1, 1] over pixel
    centres)."""
    forward = np.linspace(ahead[1], ahead[0], size)  # [m] row 0 the farthest
    left = np.linspace(lateral, -lateral, size)  # [m] column 0 the leftmost
    x, y = np.meshgrid(forward, left, indexing="ij")
    ground = np.stack([x.ravel(), y.ravel(), np.ones(x.size)])
    pixels = spec.ground_to_image() @ ground
    column, row = pixels[0] / pixels[2], pixels[1] / pixels[2]
    grid = np.stack([2.0 * column / (spec.width - 1) - 1.0,
                     2.0 * row / (spec.height - 1) - 1.0], axis=1)
    return grid.reshape(size, size, 2).astype(np.float32)


class GroundView(nn.Module):
    """(N, C, H, W) float frames -> (N, C, SIZE, SIZE) ground views (module docstring)."""

    def __init__(self, spec: CameraSpec) -> None:
        super().__init__()
        self.register_buffer("grid", torch.from_numpy(ground_grid(spec))[None])

    def forward(self, frames: torch.Tensor) -> torch.Tensor:
        grid = self.grid.expand(len(frames), -1, -1, -1).to(frames.dtype)
        return nn.functional.grid_sample(frames, grid, mode="bilinear",
                                         padding_mode="zeros", align_corners=True)
