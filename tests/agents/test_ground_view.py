"""The ground view (urbandrive.agents.ground_view): the frame resampled onto the ground."""

import numpy as np
import torch

from urbandrive.agents.ground_view import AHEAD, LATERAL, SIZE, GroundView, ground_grid
from urbandrive.envs.lane_follow import LaneFollowEnv
from urbandrive.render.camera import CameraSpec

SPEC = CameraSpec(width=64, height=64, hfov_deg=90.0, mount_height=1.6, pitch_deg=12.0,
                  offset_x=0.5, offset_y=0.0, supersample=1, fade_start=25.0, fade_end=70.0)


def test_each_view_pixel_samples_the_frame_pixel_its_ground_point_projects_to():
    frame = np.zeros((1, 2, SPEC.height, SPEC.width), np.float32)
    frame[0, 0] = np.arange(SPEC.width)[None, :]  # channel 0: the column
    frame[0, 1] = np.arange(SPEC.height)[:, None]  # channel 1: the row
    view = GroundView(SPEC)(torch.from_numpy(frame))[0].numpy()
    row, column = 40, 20  # a view pixel the camera sees
    forward = AHEAD[1] + (AHEAD[0] - AHEAD[1]) * row / (SIZE - 1)  # [m]
    left = LATERAL - 2 * LATERAL * column / (SIZE - 1)  # [m]
    u, v, w = SPEC.ground_to_image() @ np.array([forward, left, 1.0])
    assert abs(view[0, row, column] - u / w) < 1e-3 and abs(view[1, row, column] - v / w) < 1e-3
    grid = ground_grid(SPEC)
    assert grid.shape == (SIZE, SIZE, 2)
    assert np.allclose(grid[:, :, 0], -grid[:, ::-1, 0], atol=1e-5)  # left-right symmetric
    assert (np.diff(grid[:, 0, 1]) > 0).all()  # the nearer the row, the lower in the frame


def test_a_straight_lanes_centre_line_runs_down_one_column_of_the_view():
    """Real render: on a straight lane with the car aligned, the yellow centre line is
    vertical in the view, at the column of its lateral distance."""
    env = LaneFollowEnv(net="grid", observation={"type": "camera"})
    try:
        obs, _ = env.reset(seed=1)
        view = GroundView(env.observation_type.spec)(
            torch.from_numpy(obs).permute(2, 0, 1)[None].float())[0].permute(1, 2, 0).numpy()
        r, g, b = view[..., 0], view[..., 1], view[..., 2]
        yellow = (r > 120) & (g > 100) & (b < 90)
        rows = [i for i in range(8, 48) if yellow[i].any()]
        assert len(rows) > 30
        columns = [np.flatnonzero(yellow[i]).mean() for i in rows]
        assert np.ptp(columns) < 3.0  # vertical: the heading error is ~0 at a reset
    finally:
        env.close()
