"""The junction analysis' geometry: the vertex fillet behind the turning radii."""

from __future__ import annotations

import math

import numpy as np

from urbandrive.netbuild.analysis import _fillet, min_turn_radius


def _fillet_point_by_point(points: np.ndarray, tolerance: float, step: float) -> np.ndarray:
    """The fillet as it was written first, every arc point built alone: the reference the
    array version must match bit for bit (the towns' junction radii depend on it)."""
    seg = np.hypot(*np.diff(points, axis=0).T)
    points = points[np.concatenate([[True], seg > 1e-6])]
    if len(points) < 3:
        return points
    out = [points[0]]
    for i in range(1, len(points) - 1):
        a, v, b = points[i - 1], points[i], points[i + 1]
        u0, u1 = v - a, b - v
        l0, l1 = float(np.hypot(*u0)), float(np.hypot(*u1))
        u0, u1 = u0 / l0, u1 / l1
        turn = math.atan2(u0[0] * u1[1] - u0[1] * u1[0], float(u0 @ u1))
        half = abs(turn) / 2
        if half < 1e-9:
            out.append(v)
            continue
        t = min(l0 / 2, l1 / 2)
        if half < math.pi / 2 - 1e-9:
            t = min(t, tolerance * math.tan(half) / (1 / math.cos(half) - 1))
        else:
            t = 0.0
        radius = t / math.tan(half) if t > 0 else 0.0
        n = max(int(math.ceil(radius * abs(turn) / step)), 1)
        p0 = v - t * u0
        normal = np.array([-u0[1], u0[0]]) * math.copysign(1.0, turn)
        centre = p0 + radius * normal
        for k in range(n + 1):
            ang = turn * k / n
            c, s_ = math.cos(ang), math.sin(ang)
            r0 = p0 - centre
            out.append(centre + np.array([c * r0[0] - s_ * r0[1], s_ * r0[0] + c * r0[1]]))
    out.append(points[-1])
    return np.array(out)


def test_the_fillet_is_the_point_by_point_one_bit_for_bit():
    rng = np.random.default_rng(0)
    for _ in range(200):
        points = np.cumsum(rng.normal(0.0, 5.0, (int(rng.integers(2, 9)), 2)), axis=0)
        points = np.round(points, 2)  # SUMO's centimetres
        for tolerance, step in ((0.1, 0.05), (0.5, 0.2)):
            assert np.array_equal(_fillet(points, tolerance, step),
                                  _fillet_point_by_point(points, tolerance, step))


def test_a_sampled_circle_measures_as_that_circle_and_a_kink_stays_sharp():
    angles = np.linspace(0.0, math.pi / 2, 40)
    circle = np.column_stack([12.0 * np.cos(angles), 12.0 * np.sin(angles)])
    assert 10.0 < min_turn_radius(np.round(circle, 2)) < 13.0  # [m] 40 samples of r = 12 m
    kink = np.array([[0.0, 0.0], [20.0, 0.0], [20.0, 20.0]])
    assert abs(min_turn_radius(kink) - 2.0 / (math.pi / 2)) < 0.01  # window / angle
    assert min_turn_radius(np.array([[0.0, 0.0], [50.0, 0.0]])) == math.inf
