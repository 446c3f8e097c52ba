"""The semantic pass (urbandrive.render.semantic): class and depth images aligned with
the camera frame, from real SUMO scenes and the real renderer."""

from __future__ import annotations

import numpy as np
import pytest

from urbandrive.affordances import AFFORDANCES
from urbandrive.drivers import ScriptedDriver
from urbandrive.envs.lane_follow import LaneFollowEnv
from urbandrive.render.birdseye import GRASS, ROAD, WHITE, YELLOW
from urbandrive.render.semantic import CLASS_ID, CLASSES, DEPTH_MAX, class_raster
from urbandrive.render.vehicles import CLOTHES
from urbandrive.vae.data import collect_frames, load_semantic, save_frames

CLASS_COLOURS = {CLASS_ID["terrain"]: GRASS, CLASS_ID["road"]: ROAD}
SAME_GROUND = {CLASS_ID["terrain"]: (CLASS_ID["terrain"],),  # the overlays on road
               CLASS_ID["road"]: (CLASS_ID["road"], CLASS_ID["junction"],
                                  CLASS_ID["crossing"], CLASS_ID["stop_line"])}


def _scenes(net: str, steps: int, vehicles: int = 0, every: int = 10, pedestrians: int = 0):
    """(frame, classes, depth) every ``every`` steps of the scripted driver."""
    env = LaneFollowEnv(net=net, traffic={"vehicles": vehicles, "pedestrians": pedestrians},
                        observation={"camera": {"supersample": 1}})
    try:
        frame, _ = env.reset(seed=4)
        driver = ScriptedDriver(env, np.random.default_rng(0))
        driver.reset()
        for step in range(steps):
            frame, _, terminated, truncated, _ = env.step(driver.act())
            if step % every == 0:
                yield (frame, *env.observation_type.semantic())
            if terminated or truncated:
                break
    finally:
        env.close()


def test_the_class_raster_is_the_town_raster_painted_in_class_ids():
    env = LaneFollowEnv(net="grid")
    try:
        rgb = env.town_raster().image
        classes = class_raster(env.network, env.town_raster().px_per_m).image
    finally:
        env.close()
    assert classes.shape == rgb.shape[:2]
    for class_id, colour in CLASS_COLOURS.items():  # away from anti-aliased edges
        exact = (rgb == colour).all(axis=2)
        assert exact.any() and (classes[exact] == class_id).mean() > 0.99
    # the lines are thinner than a pixel: where they paint nearly their own colour
    lines = ((np.abs(rgb.astype(int) - WHITE).sum(axis=2) < 90)
             | (np.abs(rgb.astype(int) - YELLOW).sum(axis=2) < 90))
    assert lines.sum() > 1000 and (classes[lines] == CLASS_ID["marking"]).mean() > 0.9


def test_pixels_agree_with_the_frame_where_the_frame_is_plain_ground():
    """A frame pixel that shows plain road (or grass) is that class in the pass; the sky
    and the haze are void; depth grows up the image."""
    agree = total = 0
    for frame, classes, depth in _scenes("grid", 120):
        assert classes.shape == frame.shape[:2] and depth.shape == frame.shape[:2]
        assert classes.max() < len(CLASSES)
        assert (classes[0] == CLASS_ID["void"]).all() and (depth[0] == DEPTH_MAX).all()
        ground = classes != CLASS_ID["void"]
        column = depth[:, frame.shape[1] // 2]
        rows = np.flatnonzero(ground[:, frame.shape[1] // 2])
        assert (np.diff(column[rows]) <= 0).all()  # nearer towards the bottom
        for class_id, colour in CLASS_COLOURS.items():
            plain = (np.abs(frame.astype(int) - colour).sum(axis=2) < 6) & ground
            agree += int(np.isin(classes[plain], SAME_GROUND[class_id]).sum())
            total += int(plain.sum())
    assert total > 1000 and agree / total > 0.97


def test_vehicles_lights_junctions_and_stop_lines_are_their_classes():
    seen = np.zeros(len(CLASSES), bool)
    for _frame, classes, depth in _scenes("lights", 400, vehicles=40, every=5):
        seen[np.unique(classes)] = True
        vehicle = classes == CLASS_ID["vehicle"]
        if vehicle.any():  # a vehicle stands nearer than the ground behind it
            rows = np.flatnonzero(vehicle.any(axis=1))
            assert depth[vehicle].min() < DEPTH_MAX
            assert rows.size and depth[vehicle].max() <= DEPTH_MAX
    for name in ("road", "junction", "marking", "stop_line", "vehicle", "pole"):
        assert seen[CLASS_ID[name]], name
    assert seen[[CLASS_ID["lamp_red"], CLASS_ID["lamp_amber"], CLASS_ID["lamp_green"]]].any()


def test_pedestrians_are_drawn_in_clothes_and_are_their_class():
    """Where the pass says pedestrian, the frame shows a walker in a colour of clothes
    (not the road or the grass behind): they are drawn, and aligned with the pass."""
    drawn = 0
    for frame, classes, _depth in _scenes("arterial", 300, every=3, pedestrians=600):
        person = classes == CLASS_ID["pedestrian"]
        if person.sum() >= 4:
            pixels = frame[person].astype(float)
            near_clothes = np.abs(pixels[:, None, :] - CLOTHES[None]).sum(axis=2).min(axis=1)
            near_ground = np.abs(pixels[:, None, :] - np.array([ROAD, GRASS], float)[None]
                                 ).sum(axis=2).min(axis=1)
            drawn += int((near_clothes < near_ground).mean() > 0.5)
    assert drawn >= 3


def test_the_semantic_observation_gives_classes_and_depth_as_channels():
    env = LaneFollowEnv(net="lights", observation={"type": "semantic"})
    try:
        obs, _ = env.reset(seed=1)
        assert env.observation_space.shape == (64, 64, 2) and obs.dtype == np.uint8
        classes, depth = env.observation_type.semantic()
        assert np.array_equal(obs[..., 0], classes)
        assert np.array_equal(obs[..., 1], np.minimum(np.rint(depth / 0.5), 255))
    finally:
        env.close()


@pytest.mark.parametrize("count", [60])
def test_datasets_record_the_pass_and_the_affordances(tmp_path, count):
    passes: dict = {}
    frames, labels, masks, meta = collect_frames(["lights"], count, seed=2, progress=False,
                                                 semantic=passes)
    path = save_frames(tmp_path / "frames.npz", frames, labels, meta, masks, passes)
    loaded = load_semantic(path)
    assert loaded["classes"].shape == frames.shape[:3]
    assert loaded["depth"].dtype == np.float16
    assert loaded["affordances"].shape == (count, len(AFFORDANCES))
    assert meta["semantic"]["classes"] == list(CLASSES)
    # the affordances' lateral offset is the label's
    assert np.allclose(loaded["affordances"][:, 0], labels[:, 0], atol=1e-5)


def test_a_dataset_recorded_with_fewer_affordances_keeps_their_names(tmp_path):
    """A dataset collected before an affordance was added trains a town encoder on the
    ones it has; mixing it with a newer one is a clear error."""
    from urbandrive.errors import CheckpointError
    from urbandrive.pipeline import _load_semantic
    from urbandrive.vae.train import VAETrainConfig, _Targets

    passes: dict = {}
    frames, labels, masks, meta = collect_frames(["lights"], 20, seed=2, progress=False,
                                                 semantic=passes)
    new = save_frames(tmp_path / "new.npz", frames, labels, meta, masks, passes)
    older = {**passes, "affordances": passes["affordances"][:, :10]}
    old_meta = {**meta, "semantic": {**meta["semantic"],
                                     "affordances": list(AFFORDANCES[:10])}}
    old = save_frames(tmp_path / "old.npz", frames, labels, old_meta, masks, older)
    loaded = _load_semantic([str(old), str(old)])
    assert loaded["affordances"].shape == (40, 10)
    assert loaded["affordance_names"].tolist() == list(AFFORDANCES[:10])
    targets = _Targets(loaded, VAETrainConfig(affordance_weight=1.0), np.arange(40))
    assert targets.heads["affordances"] == 10
    assert np.allclose(targets.affordances[:20, 3].numpy(),
                       passes["affordances"][:, 3] / 60.0)  # junction_distance's scale
    with pytest.raises(CheckpointError, match="different affordances"):
        _load_semantic([str(old), str(new)])
