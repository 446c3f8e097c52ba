"""Town rasters cached on disk and memory-mapped, so a city-sized town is built once.

A raster is keyed by the net file's SHA-256, the ego's vClass, ``render.px_per_m``
and :data:`RASTER_VERSION` (bumped whenever drawing changes). The first start builds
it and writes ``<cache>/rasters/<key>.npy`` and its half-resolution level
``<key>.half.npy`` (each atomically), then a JSON sidecar that makes them valid; every
later start, and every SubprocVecEnv worker, maps that file read-only instead of
rebuilding. Mapped pages are shared between processes and only the ones the views
touch become resident, so memory stays small even for a 1 GB raster.

The cache folder is ``$URBANDRIVE_CACHE_DIR``, else ``~/.cache/urbandrive``. When it
cannot be written the raster is kept in memory only (with a warning).
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import tempfile
import warnings
from collections.abc import Callable
from pathlib import Path

import numpy as np

from urbandrive.io import atomic_write_text, default_file_mode
from urbandrive.render.birdseye import (
    STRIP_ROWS,
    TownPlan,
    TownRaster,
    build_town_raster,
    fits_one_raster,
    half_resolution,
    plan_town_raster,
)
from urbandrive.render.tiles import TiledRaster
from urbandrive.sim.network import Network

RASTER_VERSION = 4  # 2: painted in strips (anti-aliased edges differ at strip seams);
#                    3: with a half-resolution level beside it (<key>.half.npy);
#                    4: a net without internal links gets bridging junction lanes
#                    (other nets are painted as in 3)
_IN_PROCESS: dict[str, TownRaster] = {}


def cache_dir() -> Path:
    """The folder that holds cached rasters."""
    return Path(os.environ.get("URBANDRIVE_CACHE_DIR") or Path.home() / ".cache" / "urbandrive")


def raster_key(network: Network, px_per_m: float) -> str:
    return f"{network.sha256[:24]}_{network.vclass}_{px_per_m:g}ppm_v{RASTER_VERSION}"


def town_raster(network: Network, px_per_m: float, tiles: str = "auto") -> TownRaster:
    """The town raster for ``network``: from this process, from the disk cache, or built
    (and cached). ``tiles``: "auto" tiles a town too large for one raster
    (:mod:`urbandrive.render.tiles`), "always" tiles any town, "never" none (a town too
    large is then refused)."""
    key = raster_key(network, px_per_m)
    tiled = tiles == "always" or (tiles == "auto" and not fits_one_raster(network, px_per_m))
    memory_key = f"{key}_tiled" if tiled else key
    if memory_key not in _IN_PROCESS:
        if len(_IN_PROCESS) >= 2:  # bounded when cycling through towns
            _IN_PROCESS.pop(next(iter(_IN_PROCESS)))
        if tiled:
            folder = key + ("_local" if network.uses_local_area else "")  # other rings
            raster = TiledRaster(plan_town_raster(network, px_per_m, whole=False),
                                 cache_dir() / "tiles" / folder)
        else:
            raster = _load(key)
            if raster is None:
                with _build_lock(key):  # one process builds; the others wait, then map it
                    raster = _load(key) or _build_and_store(network, px_per_m, key)
        _IN_PROCESS[memory_key] = raster
    return _IN_PROCESS[memory_key]


@contextlib.contextmanager
def _build_lock(key: str):
    """An exclusive lock on ``<key>.lock`` in the cache folder (no lock if it cannot be
    created: then every process builds for itself)."""
    lock_path = _paths(key)[0].with_suffix(".lock")
    try:
        lock_path.parent.mkdir(parents=True, exist_ok=True)
        handle = open(lock_path, "a")  # noqa: SIM115 - held for the whole block
    except OSError:
        yield
        return
    with handle:
        fcntl.flock(handle, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


def _paths(key: str) -> tuple[Path, Path, Path]:
    """The raster, its half-resolution level and the sidecar."""
    folder = cache_dir() / "rasters"
    return folder / f"{key}.npy", folder / f"{key}.half.npy", folder / f"{key}.json"


def _load(key: str) -> TownRaster | None:
    image_path, half_path, meta_path = _paths(key)
    try:
        meta = json.loads(meta_path.read_text())
        image = np.load(image_path, mmap_mode="r", allow_pickle=False)
        half = np.load(half_path, mmap_mode="r", allow_pickle=False)
    except (OSError, ValueError):
        return None
    if image.ndim != 3 or list(image.shape) != meta["shape"] or \
            half.shape != (image.shape[0] // 2, image.shape[1] // 2, 3):
        return None
    return TownRaster(image, meta["px_per_m"], meta["origin_x"], meta["origin_y"], half)


def _build_and_store(network: Network, px_per_m: float, key: str) -> TownRaster:
    """Paint the raster strip by strip straight into a ``.npy`` file beside its final
    name (no in-memory copy, no second write, one strip mapped at a time), halve it into
    a second one, make both durable, rename them into place, then write the sidecar
    that makes them valid."""
    plan = plan_town_raster(network, px_per_m)
    image_path, half_path, meta_path = _paths(key)
    partials: list[tuple[Path, Path]] = []  # (written here, renamed to)
    try:
        image_path.parent.mkdir(parents=True, exist_ok=True)
        for target in (image_path, half_path):
            handle, name = tempfile.mkstemp(dir=target.parent, suffix=".npy.partial")
            os.close(handle)
            partials.append((Path(name), target))
        (image_partial, _), (half_partial, _) = partials
        _paint_npy(image_partial, plan)
        _halve_npy(image_partial, half_partial)
        for partial, target in partials:
            os.chmod(partial, default_file_mode())  # mkstemp makes files 0600
            os.replace(partial, target)
        partials = []
        atomic_write_text(meta_path, json.dumps(
            {"net": str(network.path), "shape": list(plan.shape), "px_per_m": px_per_m,
             "origin_x": plan.origin_x, "origin_y": plan.origin_y}))
    except OSError as exc:
        warnings.warn(f"could not cache the town raster in {image_path.parent} ({exc});"
                      " it is rebuilt in every process. Set URBANDRIVE_CACHE_DIR to a"
                      " writable folder.", RuntimeWarning, stacklevel=3)
        return build_town_raster(network, px_per_m)
    finally:
        for partial, _ in partials:  # failed or interrupted: no half-written file is left
            partial.unlink(missing_ok=True)
    return _load(key) or build_town_raster(network, px_per_m)


def _paint_npy(path: Path, plan: TownPlan) -> None:
    """Write ``plan`` as a ``.npy`` file at ``path``, on disk when this returns."""
    _write_npy_in_strips(path, plan.shape, STRIP_ROWS, plan.paint)


def _halve_npy(source: Path, path: Path) -> None:
    """Write the half-resolution level of the raster file ``source`` to ``path``."""
    image = np.load(source, mmap_mode="r", allow_pickle=False)
    offset, full_shape = image.offset, image.shape
    del image  # mapped a strip at a time below: mapped pages count as this process's
    shape = (full_shape[0] // 2, full_shape[1] // 2, 3)
    row_bytes = full_shape[1] * full_shape[2]

    def halve(strip: np.ndarray, start: int) -> None:
        rows = 2 * len(strip)
        source_strip = np.memmap(source, np.uint8, "r", offset + 2 * start * row_bytes,
                                 (rows, *full_shape[1:]))
        half_resolution(source_strip, strip)
        del source_strip

    _write_npy_in_strips(path, shape, STRIP_ROWS // 2, halve)


def _write_npy_in_strips(path: Path, shape: tuple[int, ...], strip_rows: int,
                         fill: Callable[[np.ndarray, int], None]) -> None:
    """Create a uint8 ``.npy`` file of ``shape`` at ``path`` and ``fill(strip, first_row)``
    it one mapped strip at a time; on disk when this returns. Its disk blocks are
    reserved first, so a full disk raises OSError rather than SIGBUS."""
    header = np.lib.format.open_memmap(path, mode="w+", dtype=np.uint8, shape=shape)
    offset = header.offset
    del header
    descriptor = os.open(path, os.O_RDWR)
    try:
        _reserve(descriptor, offset, os.fstat(descriptor).st_size)
        row_bytes = int(np.prod(shape[1:]))
        for start in range(0, shape[0], strip_rows):
            rows = min(strip_rows, shape[0] - start)
            if rows * row_bytes == 0:
                continue
            strip = np.memmap(path, np.uint8, "r+", offset + start * row_bytes,
                              (rows, *shape[1:]))
            fill(strip, start)
            strip.flush()
            del strip  # unmapped: its pages stay in the page cache, not in this process
        os.fsync(descriptor)
    finally:
        os.close(descriptor)


def _reserve(descriptor: int, start: int, size: int) -> None:
    """Allocate disk blocks for bytes ``start:size`` of an open file (zeros written
    where the OS has no posix_fallocate, e.g. macOS)."""
    if hasattr(os, "posix_fallocate"):
        os.posix_fallocate(descriptor, 0, size)
        return
    zeros = memoryview(bytes(1 << 24))
    os.lseek(descriptor, start, os.SEEK_SET)
    left = size - start
    while left > 0:
        left -= os.write(descriptor, zeros[: min(len(zeros), left)])
