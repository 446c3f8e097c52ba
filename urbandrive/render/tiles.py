"""Town rasters in tiles, for towns too large for one image (a city 10-20 km across).

The town's :class:`~urbandrive.render.birdseye.TownPlan` (its strokes, made once per
start) is painted tile by tile, each tile on first use, and each painted tile is cached
on disk (``<cache>/tiles/<raster key>/<row>_<col>.zlib``: the (side, side, 3) uint8
pixels row by row, deflated at level 1, written atomically), so a later start or
another worker reads it instead of painting it again. A tile is mostly flat colour:
deflated it is about 50 times smaller than its 3 MB of pixels (a city 20 km across,
every tile painted, would hold about 1 GB instead of 42 GB), and inflating it takes a
few milliseconds, in the reading thread.
The views read a *window* of WINDOW_TILES x WINDOW_TILES tiles around the ego
(:class:`TiledRaster`, a :class:`TownRaster` whose image, half-resolution level and
origin move with the ego): ``follow(x, y)`` recomposes it when the ego leaves the middle
tile by more than SLACK of a tile, so the views see at least three quarters of a tile
(a tile is TILE_METRES, 170 m, or 1,024 px if that is more) of town around the ego.

Tiles are read from disk (or painted) by one background thread. While the ego is in
the middle tile, the cached tiles beyond the window's side nearest to it are read
ahead, so a move usually finds them in memory and costs only the copy into the window
(``python benchmarks/tiles_ab.py`` measures it). The thread does the reading,
painting and caching of every tile, so the painter is never used by two threads; the
pixels do not depend on when a tile was read.

A town that fits one raster is not tiled (``render.tiles: auto``), so its pixels are
those of the whole raster. A tiled town's pixels differ from a whole raster's only
where OpenCV's anti-aliased filling depends on the image's offset: a level or two at
a few stroke edges (measured in ``tests/render/test_tiles.py``).
"""

from __future__ import annotations

import math
import os
import tempfile
import zlib
from collections import OrderedDict
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path

import cv2
import numpy as np

from urbandrive.io import default_file_mode
from urbandrive.render.birdseye import (
    SUBPIXEL_BITS,
    SUBPIXEL_ONE,
    TownPlan,
    TownRaster,
    half_resolution,
)

TILE_PX = 1024  # [px] side of a tile at least; even, so tiles halve like the whole raster
TILE_METRES = 170.0  # [m] side of a tile at least (so more pixels at a finer px_per_m)
WINDOW_TILES = 3  # the views' window is this many tiles square, the ego's in the middle
SLACK = 0.25  # [tiles] the ego may leave the middle tile by this before the window moves
TILES_IN_MEMORY = 18  # tiles kept in this process (4 MB each with their half level):
#                     the window's 9, the 4 read ahead and some behind
PAINT_MARGIN = 8  # [px] painted around a tile and cut off: OpenCV's anti-aliased fill
#                   differs at an image's edge, so no tile edge is an image edge
AA_MARGIN = (PAINT_MARGIN + 2) * SUBPIXEL_ONE  # [fixed-point px] a stroke this near may reach


class TilePainter:
    """Paints any tile of a :class:`TownPlan`, each with only the rings that can touch
    it. A ring that misses the tile adds an even number of crossings to every pixel of
    it, so leaving it out does not change an even-odd fill there."""

    def __init__(self, plan: TownPlan, tile_px: int = TILE_PX) -> None:
        self.plan = plan
        self.tile_px = tile_px
        boxes, owners = [], []
        for number, stroke in enumerate(plan.strokes):
            reach = stroke.thickness * SUBPIXEL_ONE
            for ring in stroke.rings:
                low, high = ring.min(axis=0), ring.max(axis=0)
                boxes.append((low[0] - reach, low[1] - reach, high[0] + reach,
                              high[1] + reach))
                owners.append(number)
        self._boxes = np.array(boxes, np.int64).reshape(-1, 4)  # x0, y0, x1, y1
        self._owners = np.array(owners, np.int64)
        self._rings = [ring for stroke in plan.strokes for ring in stroke.rings]
        self._area_strokes = [(number, stroke.area) for number, stroke in
                              enumerate(plan.strokes) if stroke.area is not None]

    def _tile_rings(self, hit: np.ndarray, box: tuple[int, int, int, int]):
        """(stroke number, its rings that reach ``box`` [fixed-point px]) in drawing
        order: the hit rings grouped by stroke, and each area stroke's rings there."""
        groups = []
        start = 0
        while start < len(hit):
            owner = int(self._owners[hit[start]])
            stop = start
            while stop < len(hit) and self._owners[hit[stop]] == owner:
                stop += 1
            groups.append((owner, [self._rings[i] for i in hit[start:stop]]))
            start = stop
        groups += [(owner, list(self.plan.area_rings(area, *box)))
                   for owner, area in self._area_strokes]
        return sorted(groups, key=lambda group: group[0])

    def paint(self, row: int, col: int) -> np.ndarray:
        """The (tile_px, tile_px, 3) tile at tile ``row``, ``col`` (pixels from
        ``row * tile_px``, ``col * tile_px`` of the whole raster)."""
        size = self.tile_px
        side = size + 2 * PAINT_MARGIN
        canvas = np.empty((side, side, 3), np.uint8)
        canvas[:] = self.plan.background
        x0 = (col * size - PAINT_MARGIN) * SUBPIXEL_ONE  # [fixed-point px] the canvas' corner
        y0 = (row * size - PAINT_MARGIN) * SUBPIXEL_ONE
        x1, y1 = x0 + side * SUBPIXEL_ONE, y0 + side * SUBPIXEL_ONE
        boxes = self._boxes
        hit = np.flatnonzero((boxes[:, 0] < x1 + AA_MARGIN) & (boxes[:, 2] >= x0 - AA_MARGIN)
                             & (boxes[:, 1] < y1 + AA_MARGIN) & (boxes[:, 3] >= y0 - AA_MARGIN))
        shift = np.array([x0, y0], np.int32)
        strokes = self.plan.strokes
        for owner, rings in self._tile_rings(hit, (x0 - AA_MARGIN, y0 - AA_MARGIN,
                                                   x1 + AA_MARGIN, y1 + AA_MARGIN)):
            stroke = strokes[owner]
            rings = [ring - shift for ring in rings]
            if stroke.thickness:
                cv2.polylines(canvas, rings, False, stroke.color, stroke.thickness,
                              self.plan.line_type, SUBPIXEL_BITS)
            else:
                cv2.fillPoly(canvas, rings, stroke.color, self.plan.line_type, SUBPIXEL_BITS)
        return np.ascontiguousarray(canvas[PAINT_MARGIN:-PAINT_MARGIN,
                                           PAINT_MARGIN:-PAINT_MARGIN])


class TiledRaster(TownRaster):
    """A window of the town's tiles around the ego, in the shape of a
    :class:`TownRaster`: ``image`` and ``half`` are arrays rewritten in place and
    ``origin_x``/``origin_y`` move with the window, so the views' matrices stay right."""

    def __init__(self, plan: TownPlan, folder: Path | None) -> None:
        self.tile_px = max(TILE_PX, 2 * math.ceil(TILE_METRES * plan.px_per_m / 2))
        side = WINDOW_TILES * self.tile_px
        super().__init__(np.empty((side, side, 3), np.uint8), plan.px_per_m,
                         plan.origin_x, plan.origin_y,
                         np.empty((side // 2, side // 2, 3), np.uint8))
        self.plan = plan
        self.folder = folder  # the disk cache of painted tiles; None: memory only
        self.tile_rows = -(-plan.shape[0] // self.tile_px)
        self.tile_cols = -(-plan.shape[1] // self.tile_px)
        self._painter: TilePainter | None = None
        self._tiles: OrderedDict[tuple[int, int], tuple[np.ndarray, np.ndarray]] = \
            OrderedDict()
        self._pending: dict[tuple[int, int], Future] = {}  # tiles being read ahead
        self._worker: ThreadPoolExecutor | None = None
        self._worker_pid = 0  # the process the worker thread belongs to
        self._read_ahead_for: tuple[int, int, int, int, bool] | None = None
        self._centre: tuple[int, int] | None = None
        self._known_on_disk: set[tuple[int, int]] = set()
        self.read_ahead = True  # read the cached tiles ahead (off: each on demand)
        self.tiles_painted = 0  # in this process (the rest came from disk or memory)
        self.moves = 0  # times the window was recomposed
        # the window is filled by the first follow(), which every view calls first

    def follow(self, x: float, y: float) -> None:
        """Keep world point (x, y) [m] in the window's middle tile, give or take SLACK of
        a tile (so a car on a tile's edge does not move the window back and forth)."""
        plan, size = self.plan, self.tile_px
        col = (x - plan.origin_x) * plan.px_per_m / size  # [tiles]
        row = (plan.origin_y - y) * plan.px_per_m / size
        centre = self._centre
        if centre is None or not (centre[0] - SLACK <= row < centre[0] + 1 + SLACK
                                  and centre[1] - SLACK <= col < centre[1] + 1 + SLACK):
            self._recompose(int(math.floor(row)), int(math.floor(col)))
        if self.read_ahead:
            self._read_ahead(row, col)

    def forget(self) -> None:
        """Drop the tiles held in memory and those being read ahead (the disk cache stays):
        the next window reads them again."""
        self._tiles.clear()
        self._pending.clear()
        self._read_ahead_for = None
        self._centre = None

    def _read_ahead(self, row: float, col: float) -> None:
        """Start reading the tiles just beyond the window's side nearest to tile position
        (row, col), and the corner tile towards the other axis's nearer side: those a
        move that way needs (4 tiles at most; on a cold disk cache a read can cost tens
        of milliseconds, so the reads go where the ego is heading first)."""
        centre_row, centre_col = self._centre
        along_row, along_col = row - centre_row, col - centre_col  # [tiles] in [-SLACK, 1+SLACK)
        step_row, step_col = (1 if along_row >= 0.5 else -1), (1 if along_col >= 0.5 else -1)
        to_row_side = 1 - along_row if step_row > 0 else along_row  # [tiles] to that edge
        to_col_side = 1 - along_col if step_col > 0 else along_col
        by_rows = to_row_side <= to_col_side
        key = (centre_row, centre_col, step_row, step_col, by_rows)
        if key == self._read_ahead_for:
            return
        self._read_ahead_for = key
        self._collect_read_ahead()
        far_row, far_col = centre_row + 2 * step_row, centre_col + 2 * step_col
        if by_rows:
            wanted = [(far_row, centre_col + k) for k in (-1, 0, 1)]
        else:
            wanted = [(centre_row + k, far_col) for k in (-1, 0, 1)]
        for tile in [*wanted, (far_row, far_col)]:
            if tile not in self._tiles and tile not in self._pending and self._on_disk(*tile):
                self._pending[tile] = self._executor().submit(self._read_or_paint, *tile)

    def _collect_read_ahead(self) -> None:
        """Move the tiles read ahead that are ready into memory (oldest first out)."""
        for key in [key for key, future in self._pending.items() if future.done()]:
            self._remember(key, self._pending.pop(key).result())

    def _recompose(self, row: int, col: int) -> None:
        """Fill the window with the tiles around tile ``row``, ``col``."""
        self._centre, self.moves = (row, col), self.moves + 1
        plan, size = self.plan, self.tile_px
        first_row, first_col = row - WINDOW_TILES // 2, col - WINDOW_TILES // 2
        half_px = size // 2
        for i in range(WINDOW_TILES):
            for j in range(WINDOW_TILES):
                tile, half = self._tile(first_row + i, first_col + j)
                self.image[i * size:(i + 1) * size, j * size:(j + 1) * size] = tile
                self.half[i * half_px:(i + 1) * half_px, j * half_px:(j + 1) * half_px] = half
        self.origin_x = plan.origin_x + first_col * size / plan.px_per_m
        self.origin_y = plan.origin_y - first_row * size / plan.px_per_m

    def half_resolution(self) -> np.ndarray:
        return self.half

    def _tile(self, row: int, col: int) -> tuple[np.ndarray, np.ndarray]:
        """A tile and its half-resolution level: from memory, read ahead, disk, or
        painted."""
        key = (row, col)
        if key in self._tiles:
            self._tiles.move_to_end(key)
            return self._tiles[key]
        if not self._in_town(row, col):
            tile = np.empty((self.tile_px, self.tile_px, 3), np.uint8)
            tile[:] = self.plan.background  # beyond the town
            entry = (tile, half_resolution(tile))
        else:
            future = self._pending.pop(key, None) or \
                self._executor().submit(self._read_or_paint, row, col)
            entry = future.result()
        self._remember(key, entry)
        return entry

    def _remember(self, key: tuple[int, int], entry: tuple[np.ndarray, np.ndarray]) -> None:
        self._tiles[key] = entry
        self._tiles.move_to_end(key)
        while len(self._tiles) > TILES_IN_MEMORY:
            self._tiles.popitem(last=False)

    def _in_town(self, row: int, col: int) -> bool:
        return 0 <= row < self.tile_rows and 0 <= col < self.tile_cols

    def _on_disk(self, row: int, col: int) -> bool:
        """Whether the tile is cached on disk (only those are read ahead: painting one
        that may never be seen would keep the thread from the tiles that are)."""
        if (row, col) in self._known_on_disk:
            return True
        path = self._path(row, col)
        found = path is not None and self._in_town(row, col) and path.exists()
        if found:  # a cached tile stays cached: no stat for it again
            self._known_on_disk.add((row, col))
        return found

    def _executor(self) -> ThreadPoolExecutor:
        """The one thread that reads and paints tiles (a new one after a fork, whose
        child has no threads and whose parent's pending reads never finish there)."""
        if self._worker is None or self._worker_pid != os.getpid():
            self._worker = ThreadPoolExecutor(1, thread_name_prefix="urbandrive-tiles")
            self._worker_pid = os.getpid()
            self._pending.clear()
        return self._worker

    def _read_or_paint(self, row: int, col: int) -> tuple[np.ndarray, np.ndarray]:
        """In the worker thread: the tile from disk, or painted and cached."""
        tile = self._load(row, col)
        if tile is None:
            if self._painter is None:
                self._painter = TilePainter(self.plan, self.tile_px)
            tile = self._painter.paint(row, col)
            self.tiles_painted += 1  # only this thread counts
            self._store(row, col, tile)
        return tile, half_resolution(tile)

    def __getstate__(self) -> dict:
        """Pickled without its thread and pending reads (the copy starts its own)."""
        state = self.__dict__.copy()
        state.update(_worker=None, _worker_pid=0, _pending={}, _read_ahead_for=None)
        return state

    def _path(self, row: int, col: int) -> Path | None:
        return None if self.folder is None else self.folder / f"{row}_{col}.zlib"

    def _load(self, row: int, col: int) -> np.ndarray | None:
        """The cached tile, or None where it is missing or damaged. One read and one
        inflate, both outside Python's lock, so the main thread runs on meanwhile."""
        path = self._path(row, col)
        if path is None:
            return None
        try:
            pixels = zlib.decompress(path.read_bytes())
        except (OSError, zlib.error):
            return None
        shape = (self.tile_px, self.tile_px, 3)
        if len(pixels) != math.prod(shape):
            return None
        return np.frombuffer(pixels, np.uint8).reshape(shape)

    def _store(self, row: int, col: int, tile: np.ndarray) -> None:
        """Write the tile atomically (a temporary file renamed into place); a cache that
        cannot be written is left alone (the tile stays in memory)."""
        path = self._path(row, col)
        if path is None:
            return
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            handle, name = tempfile.mkstemp(dir=path.parent, suffix=".zlib.partial")
        except OSError:
            return
        try:
            with os.fdopen(handle, "wb") as out:
                out.write(zlib.compress(np.ascontiguousarray(tile).tobytes(), 1))
            os.chmod(name, default_file_mode())  # mkstemp makes files 0600
            os.replace(name, path)
        except BaseException as exc:  # interrupted or failed: no partial file is left
            Path(name).unlink(missing_ok=True)
            if not isinstance(exc, OSError):
                raise
