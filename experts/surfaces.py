"""Surfaces of a depth frame: normals, the floor's height, and the heights of horizontal surfaces seen.

The floor fit and the height map serve the registration's z estimate
(:mod:`~awesomedog_gym.experts.registration`); the normals sort a frame's points into horizontal
(the floor, obstacles' tops) and steep (cones' sides, faces). World frame: x east, y north, z up, m.
"""

from __future__ import annotations

import math

import numpy as np

#: m: the lowest ground the floor estimate may confuse with the floor: the generator's lowest
#: step (``course_gen.DIFFICULTIES['easy'].step_height[0]``) stands this far above the floor.
LOWEST_OBSTACLE = 0.03

#: A surface whose normal is within this of vertical is horizontal (2 degrees: half the gentlest
#: ramp the generator makes, ``course_gen.DIFFICULTIES['easy'].ramp_deg[0]`` = 4): the floor and the
#: obstacles' tops, not a ramp nor a face. The ray-cast depth is exact, so a plane's normals are too.
HORIZONTAL_NORMAL_Z = math.cos(math.radians(2.0))

#: A surface whose normal's vertical part is below this is steep (steeper than 45 degrees): a
#: cone's side (73 degrees), a box's face; not the floor, a step's top or a ramp (12 at most).
STEEP_NORMAL_Z = math.cos(math.radians(45.0))


def fit_floor_height(
    points: np.ndarray,
    centre_xy: np.ndarray,
    expected: float,
    window: float,
    near_field: float,
    bin_size: float,
    min_points: int,
) -> float | None:
    """Height (m) of the lowest large horizontal plane among ``points`` (N, 3) within ``near_field``
    m of ``centre_xy`` and ``window`` m of ``expected``; None if no bin holds ``min_points``.

    The points' heights are binned (``bin_size``, bins aligned on ``expected - window``); the floor
    is the lowest bin holding ``min_points`` that, with the bin above, holds more points than the
    three bins above those and the three below it (a horizontal plane fills one or two bins; a
    ramp spreads over many;
    obstacles stand on the floor, so their flat tops are higher); its height is the median of
    the points in it and its two neighbours (a plane lying on a bin edge)."""
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) == 0:
        return None
    rel = pts[:, :2] - np.asarray(centre_xy, dtype=float)
    z = pts[:, 2]
    keep = (np.einsum("ij,ij->i", rel, rel) <= near_field * near_field) & (np.abs(z - expected) <= window)
    z = z[keep]
    if len(z) < min_points:
        return None
    lo = expected - window
    bins = np.floor((z - lo) / bin_size).astype(np.int64)
    counts = np.pad(np.bincount(bins), (3, 4))
    # A horizontal plane fills one or two bins, more than the three above or the three below hold;
    # a ramp (>= 4 deg) spreads evenly over many (its foot too, and its top cut by the window).
    pair = counts[3:-4] + counts[4:-3]
    above = counts[5:-2] + counts[6:-1] + counts[7:]
    below = counts[:-7] + counts[1:-6] + counts[2:-5]
    large = np.flatnonzero((counts[3:-4] >= min_points) & (pair > above) & (pair > below))
    if len(large) == 0:
        return None
    b = int(large[0])
    near = np.abs(bins - b) <= 1
    return float(np.median(z[near]))


def image_normals(points_grid: np.ndarray, depth: np.ndarray, focal: float) -> np.ndarray:
    """(H, W, 3) unit surface normals of an (H, W, 3) grid of a depth image's points (any frame, m;
    NaN where no point), from the cross product of the central differences along the rows and
    columns; NaN where a neighbour is missing or lies across a depth edge: farther than
    ``4 z / focal`` (two pixels' span at up to 60 degrees of incidence) from the pixel's point at
    z-depth ``z`` (m, ``focal`` in px)."""
    g = np.asarray(points_grid, dtype=float)
    out = np.full(g.shape, np.nan)
    if g.shape[0] < 3 or g.shape[1] < 3:
        return out
    du = g[1:-1, 2:] - g[1:-1, :-2]
    dv = g[2:, 1:-1] - g[:-2, 1:-1]
    limit = 4.0 * np.asarray(depth, dtype=float)[1:-1, 1:-1] / focal
    with np.errstate(invalid="ignore"):
        ok = (np.einsum("ijk,ijk->ij", du, du) <= limit * limit) & (np.einsum("ijk,ijk->ij", dv, dv) <= limit * limit)
        n = np.empty_like(du)
        n[..., 0] = du[..., 1] * dv[..., 2] - du[..., 2] * dv[..., 1]
        n[..., 1] = du[..., 2] * dv[..., 0] - du[..., 0] * dv[..., 2]
        n[..., 2] = du[..., 0] * dv[..., 1] - du[..., 1] * dv[..., 0]
        length = np.sqrt(np.einsum("ijk,ijk->ij", n, n))
        ok &= length > 0
        n /= np.where(ok, length, 1.0)[..., None]
    np.copyto(n, np.nan, where=~ok[..., None])
    out[1:-1, 1:-1] = n
    return out


class HeightMap:
    """Heights (m) of the horizontal surfaces seen so far, per cell of edge ``cell`` m (world frame):
    each cell's lowest and highest point and their count; a cell whose points span more than
    ``spread`` m (an edge between the floor and an obstacle's top) has no height. Sparse (sorted
    keys), vectorised."""

    _SHIFT = 1 << 30

    def __init__(self, cell: float, spread: float) -> None:
        self.cell, self.spread = float(cell), float(spread)
        self.reset()

    def reset(self) -> None:
        self._keys = np.empty(0, dtype=np.int64)
        self._low = np.empty(0)
        self._high = np.empty(0)

    def __len__(self) -> int:
        return len(self._keys)

    def _keys_of(self, points: np.ndarray) -> np.ndarray:
        k = np.floor(points[:, :2] / self.cell).astype(np.int64) + self._SHIFT
        return (k[:, 0] << 32) | k[:, 1]

    def heights(self, points: np.ndarray) -> np.ndarray:
        """(N,) the height of each point's cell, NaN where none (unseen, or an edge)."""
        out = np.full(len(points), np.nan)
        if len(self._keys) == 0 or len(points) == 0:
            return out
        keys = self._keys_of(points)
        pos = np.minimum(np.searchsorted(self._keys, keys), len(self._keys) - 1)
        hit = self._keys[pos] == keys
        flat = hit & (self._high[pos] - self._low[pos] <= self.spread)
        out[flat] = 0.5 * (self._low[pos[flat]] + self._high[pos[flat]])
        return out

    def insert(self, points: np.ndarray) -> None:
        """Fold ``points`` (N, 3) on horizontal surfaces into their cells."""
        if len(points) == 0:
            return
        keys, inverse = np.unique(self._keys_of(points), return_inverse=True)
        low = np.full(len(keys), np.inf)
        high = np.full(len(keys), -np.inf)
        np.minimum.at(low, inverse, points[:, 2])
        np.maximum.at(high, inverse, points[:, 2])
        all_keys = np.concatenate([self._keys, keys])
        all_low = np.concatenate([self._low, low])
        all_high = np.concatenate([self._high, high])
        merged, inv = np.unique(all_keys, return_inverse=True)
        self._low = np.full(len(merged), np.inf)
        self._high = np.full(len(merged), -np.inf)
        np.minimum.at(self._low, inv, all_low)
        np.maximum.at(self._high, inv, all_high)
        self._keys = merged
