"""Frame datasets: collect front-camera frames with the noisy scripted driver.

This is the paper's "drive around the town and record ~10,000 frames": random
spawns over the whole town, random turns, steering noise, drifts towards the lane
edge with recoveries, and varied speeds. Frames are stored exactly as the camera
observation produces them (uint8, H x W x 3) in an ``.npz`` with a JSON ``meta``
entry (nets and their hashes, camera config, seed and frame count) and per-frame
``labels`` (LABELS: lateral offset [m], heading error [rad], speed [m/s], and 1 on a
junction-internal lane) that the linear probe uses; the VAE never sees them. A
``traffic_masks`` entry (bit-packed along the width) marks each frame's pixels that
other vehicles and traffic signals drew, for a reconstruction loss that weighs them
(``VAETrainConfig.traffic_weight``). With ``semantic``, each frame's semantic pass
(``classes``, (N, H, W) uint8; ``depth``, (N, H, W) float16 [m]; see
:mod:`urbandrive.render.semantic`) and its affordances (``affordances``, (N, A)
float32 in :data:`urbandrive.affordances.AFFORDANCES` order, unscaled, their names in
``meta["semantic"]["affordances"]``: a dataset recorded before an affordance was added
keeps its own, and :func:`load_semantic` names them) are recorded too,
the training targets of an encoder that carries what driving needs.
"""

from __future__ import annotations

import dataclasses
import json
import zipfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

import urbandrive
from urbandrive.affordances import AFFORDANCES, affordances
from urbandrive.config import overlay, parse_key_values
from urbandrive.drivers import DriverOptions, ScriptedDriver
from urbandrive.envs.lane_follow import LaneFollowEnv
from urbandrive.errors import CheckpointError, ConfigError, InputNotFoundError
from urbandrive.io import atomic_write
from urbandrive.render.semantic import CLASSES

# The collection driver keeps to the centre line through tight bends (inside_of_bends
# off), so the pipeline's frames do not depend on the driver's rule for tight bends.
COLLECT_DRIVER = DriverOptions(target_speed=6.0, speed_range=(2.0, 8.3), steer_noise=0.03,
                               drift_rate=0.15, drift_offset=(0.5, 1.3),
                               inside_of_bends=False)
EPISODE_STEPS = 400  # [steps] short episodes spread the spawns over the town
LABELS = ("lateral_offset", "heading_error", "speed", "on_junction")


def collect_frames(nets: Sequence[str], frames: int, seed: int = 0,
                   env_overrides: dict[str, Any] | None = None,
                   progress: bool = True, driver: DriverOptions = COLLECT_DRIVER,
                   semantic: dict[str, np.ndarray] | None = None, stride: int = 1
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
    """Drive each net in turn and record ``frames`` camera frames in total, one every
    ``stride`` steps (a larger stride spreads a town's few frames over a longer drive).
    Returns (frames, labels, traffic masks (N, H, W) bool, meta). A ``semantic`` dict is
    filled with the frames' ``classes``, ``depth`` and ``affordances`` (module
    docstring)."""
    if frames < 1:
        raise ConfigError(f"--frames must be at least 1, got {frames}")
    if stride < 1:
        raise ConfigError(f"--stride must be at least 1, got {stride}")
    rng = np.random.default_rng(seed)
    shares = np.diff(np.linspace(0, frames, len(nets) + 1).round().astype(int))
    chunks, label_chunks, mask_chunks, net_meta, camera = [], [], [], [], None
    passes: list[dict[str, np.ndarray]] = []
    envs = [LaneFollowEnv(**_collect_overrides(net, env_overrides)) for net in nets[:1]]
    bar = tqdm(total=frames, desc="collect", unit="frame", disable=not progress)
    for index, (net, share) in enumerate(zip(nets, shares, strict=True)):
        env = envs[0] if index == 0 else LaneFollowEnv(**_collect_overrides(net, env_overrides))
        try:
            part: dict[str, np.ndarray] | None = {} if semantic is not None else None
            frames_part, labels_part, masks_part = _drive_and_record(env, int(share), rng, bar,
                                                                     driver, part, stride)
            if part is not None:
                passes.append(part)
            chunks.append(frames_part)
            label_chunks.append(labels_part)
            mask_chunks.append(masks_part)
            net_meta.append({"path": str(env.network.path), "sha256": env.network.sha256})
            camera = env.config["observation"]["camera"]
        finally:
            env.close()
    bar.close()
    meta = {"nets": net_meta, "camera": camera, "seed": seed, "frames": frames,
            "stride": stride,
            "driver": dataclasses.asdict(driver), "labels": list(LABELS),
            "urbandrive": urbandrive.__version__}
    if semantic is not None:
        semantic.update({key: np.concatenate([p[key] for p in passes]) for key in passes[0]})
        meta["semantic"] = {"classes": list(CLASSES), "affordances": list(AFFORDANCES)}
    return (np.concatenate(chunks), np.concatenate(label_chunks), np.concatenate(mask_chunks),
            meta)


def _collect_overrides(net: str, extra: dict[str, Any] | None) -> dict[str, Any]:
    return overlay({"net": net, "observation": {"type": "camera"},
                    "termination": {"max_episode_steps": EPISODE_STEPS}}, extra, strict=False)


def driver_options(overrides: Sequence[str] = ()) -> DriverOptions:
    """The collection driver with ``key=value`` overrides (values parsed literally by
    ``yaml.safe_load``, e.g. ``steer_noise=0.06`` or ``drift_offset=[0.5,1.5]``)."""
    known = {field.name for field in dataclasses.fields(DriverOptions)}
    changes = parse_key_values(overrides, "--driver")
    unknown = [item for item in overrides if item.partition("=")[0].strip() not in known]
    if unknown:
        raise ConfigError(f"--driver takes key=value with a key among {sorted(known)};"
                          f" got {', '.join(repr(item) for item in unknown)}")
    return dataclasses.replace(COLLECT_DRIVER, **{
        key: tuple(value) if isinstance(value, list) else value for key, value in changes.items()})


def _drive_and_record(env: LaneFollowEnv, count: int, rng: np.random.Generator,
                      bar: tqdm, options: DriverOptions,
                      semantic: dict[str, np.ndarray] | None = None, stride: int = 1
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    frames = np.empty((count, *env.observation_space.shape), np.uint8)
    labels = np.empty((count, len(LABELS)), np.float32)
    masks = np.empty(frames.shape[:3], bool)
    if semantic is not None:
        semantic["classes"] = np.empty(frames.shape[:3], np.uint8)
        semantic["depth"] = np.empty(frames.shape[:3], np.float16)
        semantic["affordances"] = np.empty((count, len(AFFORDANCES)), np.float32)
    camera = env.observation_type
    driver = ScriptedDriver(env, rng, options)
    obs, info = env.reset(seed=int(rng.integers(2**31 - 1)))  # later resets only re-place
    driver.reset()
    done = False
    for step in range(count * stride):
        if done:
            obs, info = env.reset()
            driver.reset()
        if step % stride == 0:
            i = step // stride
            frames[i] = obs
            labels[i] = _labels(info)
            masks[i] = camera.traffic_mask()
            if semantic is not None:
                semantic["classes"][i], semantic["depth"][i] = camera.semantic()
                found = affordances(env)
                semantic["affordances"][i] = [found[name] for name in AFFORDANCES]
            bar.update(1)
        obs, _, terminated, truncated, info = env.step(driver.act())
        done = terminated or truncated
    return frames, labels, masks


def _labels(info: dict[str, Any]) -> list[float]:
    return [info["lateral_offset"], info["heading_error"], info["speed"],
            float(info["lane_id"].startswith(":"))]


def save_frames(path: str | Path, frames: np.ndarray, labels: np.ndarray,
                meta: dict[str, Any], traffic_masks: np.ndarray | None = None,
                semantic: dict[str, np.ndarray] | None = None) -> Path:
    """Write frames, labels, traffic masks ((N, H, W) bool, optional), the semantic
    pass and affordances (optional, as :func:`collect_frames` fills them) and metadata
    to ``path`` (.npz) atomically."""
    path = Path(path)
    extra = {} if traffic_masks is None else {
        "traffic_masks": np.packbits(traffic_masks, axis=2)}
    extra.update(semantic or {})
    with atomic_write(path) as handle:
        np.savez(handle, frames=frames, labels=labels, meta=np.array(json.dumps(meta)),
                 **extra)
    return path


def load_labels(path: str | Path) -> np.ndarray:
    """The per-frame labels of a dataset (columns named by ``meta["labels"]``)."""
    with np.load(path, allow_pickle=False) as data:
        return data["labels"]


def load_semantic(path: str | Path) -> dict[str, np.ndarray]:
    """A dataset's semantic pass and affordances: ``classes``, ``depth``,
    ``affordances`` and ``affordance_names`` (the affordances' columns, as recorded; see
    the module docstring)."""
    with np.load(path, allow_pickle=False) as data:
        if "classes" not in data:
            raise CheckpointError(f"{path} has no semantic pass; collect it again with"
                                  " 'train.py collect --semantic'")
        found = {key: data[key] for key in ("classes", "depth", "affordances")}
        names = json.loads(str(data["meta"])).get("semantic", {}).get("affordances")
    names = list(names or AFFORDANCES[:found["affordances"].shape[1]])
    if len(names) != found["affordances"].shape[1] or not set(names) <= set(AFFORDANCES):
        raise CheckpointError(f"{path}: its affordances ({names}) do not match its columns or"
                              " this version's; collect it again with 'train.py collect"
                              " --semantic'")
    found["affordance_names"] = np.array(names)
    return found


def load_traffic_masks(path: str | Path) -> np.ndarray:
    """(N, H, W) bool: each frame's pixels drawn by other vehicles and signals."""
    with np.load(path, allow_pickle=False) as data:
        if "traffic_masks" not in data:
            raise CheckpointError(f"{path} has no traffic masks (it was collected before they were"
                                  " recorded); collect it again with 'train.py collect'")
        packed, width = data["traffic_masks"], data["frames"].shape[2]
    return np.unpackbits(packed, axis=2, count=width).astype(bool)


def load_frames(path: str | Path) -> tuple[np.ndarray, dict[str, Any]]:
    """Read a dataset written by :func:`save_frames` (no pickles are loaded)."""
    path = Path(path)
    if not path.is_file():
        raise InputNotFoundError(f"frame dataset not found: {path}. Make one with"
                                 " 'python train.py collect --out PATH'.")
    try:
        with np.load(path, allow_pickle=False) as data:
            return data["frames"], json.loads(str(data["meta"]))
    except (KeyError, ValueError, OSError, EOFError, zipfile.BadZipFile) as exc:
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise CheckpointError(f"{path} is not a complete frame dataset made by 'train.py collect'"
                              f" ({reason}); collect it again") from None


def load_datasets(paths: Sequence[str | Path]) -> tuple[np.ndarray, dict, list[dict]]:
    """Concatenate datasets made with the same camera; returns frames, camera, metadata."""
    chunks, metas = [], []
    for path in paths:
        frames, meta = load_frames(path)
        if metas and meta["camera"] != metas[0]["camera"]:
            raise CheckpointError(f"{path} was recorded with camera {meta['camera']}, but"
                                  f" {paths[0]} with {metas[0]['camera']}; train on datasets"
                                  " of one camera.")
        chunks.append(frames)
        metas.append({**meta, "path": str(path)})
    if not chunks:
        raise ConfigError("no frame datasets given")
    return np.concatenate(chunks), metas[0]["camera"], metas
