"""Nets as other people build them: a small conformance corpus, tried in one multi-net
call of ``evaluate.py --driver scripted`` (scripts/conformance.py runs the whole one)."""

from __future__ import annotations

import json
import math

import pytest
from shapely.geometry import Polygon

from urbandrive.cli.evaluate import main as evaluate_main
from urbandrive.envs.lane_follow import LaneFollowEnv
from urbandrive.netbuild.variants import VARIANTS, rebuild
from urbandrive.netgen import generate_town
from urbandrive.sim.network import load_network, resolve_net_path


@pytest.fixture(scope="module")
def corpus(tmp_path_factory) -> list[str]:
    """grid and a procedural town rebuilt with netconvert's defaults (turnarounds), for
    left-hand traffic and without internal links."""
    folder = tmp_path_factory.mktemp("corpus")
    sources = {"grid": resolve_net_path("grid"), "procedural_2003": generate_town(2003)}
    return [str(rebuild(source, folder / f"{name}_{variant}.net.xml", variant))
            for name, source in sources.items() for variant in VARIANTS]


def test_the_variants_are_what_they_say(corpus):
    by_name = {net.rsplit("/", 1)[-1].split(".")[0]: load_network(net) for net in corpus}
    assert all(any(m.turns_back for moves in n.outgoing.values() for m in moves)
               for n in by_name.values())  # netconvert's default turnarounds
    assert by_name["grid_lefthand"].lefthand and not by_name["grid_turnarounds"].lefthand
    bridged = by_name["grid_no_internal_links"]
    assert all(lane.startswith(":bridge:") for lane, info in bridged.lanes.items()
               if info.internal)  # no internal lane of SUMO's own: bridges of ours
    assert all(move.via_lanes for moves in bridged.outgoing.values() for move in moves)


def test_the_scripted_driver_drives_the_corpus_cleanly(corpus, tmp_path):
    out = tmp_path / "eval.json"
    argv = ["--driver", "scripted", "--episodes", "4", "--jobs", "2", "--out", str(out)]
    for net in corpus:
        argv += ["--net", net]
    assert evaluate_main(argv) == 0
    results = json.loads(out.read_text())["scripted"]
    assert set(results) == set(corpus)
    for net, result in results.items():
        summary = result["summary"]
        assert summary["success_rate"] == 1.0, (net, [e["reason"] for e in result["episodes"]])
        assert summary["infraction_counts"]["off_road"] == 0
        assert summary["infraction_counts"]["wrong_way"] == 0


def test_a_sliver_off_the_road_is_a_seam_and_a_corner_off_it_is_not():
    """The off-road test forgives a footprint whose four corners are on the road and
    whose overhang is nowhere SEAM_WIDTH wide (a seam of the drivable area), nothing
    more: a kerb's corner poking into the car's side is off the road."""
    from shapely.geometry import box as rectangle

    from urbandrive.envs.infractions import SEAM_WIDTH, on_a_seam
    from urbandrive.sim.network import overhang

    env = LaneFollowEnv(net="grid", observation="kinematics")
    try:
        env.reset(seed=0)
        lane = env.lane
        x, y, heading = lane.pose_at(lane.length / 2)
        c, s = math.cos(heading), math.sin(heading)

        def box(offset: float) -> Polygon:  # the car's rectangle, moved left by offset
            half_l, half_w = env.limits.length / 2, env.limits.width / 2
            cx, cy = x - offset * s, y + offset * c
            return Polygon([(cx + dx * c - dy * s, cy + dx * s + dy * c)
                            for dx, dy in ((half_l, half_w), (half_l, -half_w),
                                           (-half_l, -half_w), (-half_l, half_w))])

        area = env.network.prepared_area(env.config["termination"]["offroad_margin"])
        assert on_a_seam(area, box(0.0))  # all on the road
        far = box(-(lane.width / 2 + 2.0))  # off the right edge of the road
        assert not area.contains(far) and not on_a_seam(area, far)
        assert SEAM_WIDTH <= 0.1
        wedge = overhang(area, box(0.0).union(rectangle(x - 0.5, y - 0.5, x + 0.5,
                                                             y + 0.5)))
        assert wedge.is_empty  # a shape on the road has no overhang at all
    finally:
        env.close()

