"""The shared-memory block of a :class:`~urbandrive.agents.vec.shm_vec_env.SharedMemoryVecEnv`:
one ``/dev/shm`` file holding every worker's observation, action, reward, done, status,
command and numeric infos, as numpy arrays; and the codes the two sides exchange in it."""

from __future__ import annotations

import mmap
import os
import tempfile
from collections.abc import Mapping, Sequence

import numpy as np
from gymnasium import spaces

ALIGN = 64  # [bytes] each shared array starts on a cache line

# worker status after a step, in shared memory
OK, EPISODE_END, FAILED = 0, 1, 2
# command codes in shared memory: a step, or a pickled message waiting on the pipe
STEP, MESSAGE = 1, 2

Layout = list[tuple[str, tuple[int, ...], str]]  # (name, shape, numpy dtype string)


def block_offsets(layout: Layout) -> tuple[list[int], int]:
    """Byte offsets of the arrays of ``layout`` and the block's total size."""
    offsets, size = [], 0
    for _, shape, dtype in layout:
        offsets.append(size)
        nbytes = int(np.prod(shape, dtype=np.int64)) * np.dtype(dtype).itemsize
        size += -(-nbytes // ALIGN) * ALIGN
    return offsets, max(size, ALIGN)


def array_views(block: mmap.mmap, layout: Layout) -> dict[str, np.ndarray]:
    """Numpy arrays over ``block``, one per entry of ``layout``."""
    offsets, _ = block_offsets(layout)
    return {name: np.ndarray(shape, np.dtype(dtype), buffer=block, offset=offset)
            for (name, shape, dtype), offset in zip(layout, offsets, strict=True)}


def create_block(size: int) -> tuple[mmap.mmap, str]:
    """A new zeroed shared-memory file of ``size`` bytes, mapped; and its path."""
    folder = "/dev/shm" if os.path.isdir("/dev/shm") else None
    fd, path = tempfile.mkstemp(prefix="urbandrive-vec-", dir=folder)
    try:
        os.ftruncate(fd, size)
        return mmap.mmap(fd, size), path
    finally:
        os.close(fd)


def open_block(path: str, size: int) -> mmap.mmap:
    fd = os.open(path, os.O_RDWR)
    try:
        return mmap.mmap(fd, size)
    finally:
        os.close(fd)


def info_columns(info_keys: Sequence[str] | Mapping[str, int]) -> list[tuple[str, int, int]]:
    """``(key, start, stop)`` columns of the per-step info array."""
    sizes = dict(info_keys) if isinstance(info_keys, Mapping) else dict.fromkeys(info_keys, 1)
    slices, start = [], 0
    for key, size in sizes.items():
        if size < 1:
            raise ValueError(f"info key {key!r} needs a size of at least 1, got {size}")
        slices.append((key, start, start + size))
        start += size
    return slices


def step_layout(num_envs: int, observation_space: spaces.Space, action_space: spaces.Space,
            info_width: int) -> Layout:
    for name, space in (("observation", observation_space), ("action", action_space)):
        if isinstance(space, (spaces.Dict, spaces.Tuple)) or space.shape is None:
            raise TypeError(f"SharedMemoryVecEnv takes array {name} spaces (Box, Discrete,"
                            f" MultiBinary, ...), not {space}")
    n = num_envs
    return [("obs", (n, *observation_space.shape), observation_space.dtype.str),
            ("actions", (n, *action_space.shape), action_space.dtype.str),
            ("rewards", (n,), "<f8"), ("dones", (n,), "|b1"), ("status", (n,), "|u1"),
            ("command", (n,), "|u1"), ("info", (n, max(info_width, 1)), "<f8")]
