"""Map 1 from heights over the local ground: obstacles are what the dog cannot climb, wherever it stands.

The original projected the band z in [0.15, 5] m of the voxel map (absolute heights above the
course's floor). That band only separates cones from terrain while every climbable surface lies
below its floor: a 0.104 m stair tier on a 0.10 m band is a wall, a cone standing on a 0.14 m tier
reaches 0.327 m, and a drifting z moves everything. Here an obstacle is a cell that rises more than
``obstacle_rise`` above the lowest surface within ``ground_radius`` of it (legged navigation's
"step height" test on an elevation map, as elevation_mapping / traversability estimators do):

- :class:`ElevationMap` keeps, per map cell, the highest point seen in it (m, world z; NaN = none).
  It is fed the obstacle points of each frame (ground points excluded by the mapper's filter).
- :func:`relative_obstacle_map` reads map 2 (which cells hold something above the ground, which
  are free floor, which unknown) with those heights and marks the cells whose rise over their local
  ground exceeds ``obstacle_rise``: a cone (0.187 m over whatever it stands on) is one, a step,
  tier or ramp the gait climbs (at most ``CLIMB_LIMIT`` 0.10 m per rise) is not.

World frame: x east, y north, z up, metres. Cells follow :class:`OccupancyGrid` (row = y, col = x).
"""

from __future__ import annotations

import numpy as np

from awesomedog_gym.experts.occupancy_grid import FREE, OCCUPIED, UNKNOWN, OccupancyGrid


class ElevationMap:
    """Per cell of ``layout``'s grid, the highest point inserted in it (m, world z; NaN: none yet).

    ``layout``: an :class:`OccupancyGrid` whose resolution, size and origin the heights share (the
    mapper's 2D maps). The value only grows: the world is static, and a cell seen first from afar
    (a low ray grazing a cone's foot) gets its true top when a later frame sees more of it.
    """

    def __init__(self, layout: OccupancyGrid) -> None:
        self.resolution = layout.resolution
        self.width = layout.width
        self.height = layout.height
        self.origin = layout.origin
        self.top = np.full((self.height, self.width), np.nan, dtype=np.float32)

    def reset(self) -> None:
        """Forget every height."""
        self.top[:] = np.nan

    def insert(self, points_world: np.ndarray) -> None:
        """Raise each cell's height to the highest of ``points_world`` (N, 3) m that fall in it."""
        pts = np.asarray(points_world, dtype=np.float64)
        if len(pts) == 0:
            return
        col = np.floor((pts[:, 0] - self.origin[0]) / self.resolution).astype(np.int64)
        row = np.floor((pts[:, 1] - self.origin[1]) / self.resolution).astype(np.int64)
        inside = (col >= 0) & (col < self.width) & (row >= 0) & (row < self.height)
        if not np.any(inside):
            return
        cell = row[inside] * self.width + col[inside]
        z = pts[inside, 2].astype(np.float32)
        # Highest z per cell without a per-point loop: sort by (cell, z), keep each cell's last.
        order = np.lexsort((z, cell))
        cell, z = cell[order], z[order]
        last = np.ones(len(cell), dtype=bool)
        last[:-1] = cell[1:] != cell[:-1]
        flat = self.top.reshape(-1)
        cells, tops = cell[last], z[last]
        flat[cells] = np.fmax(flat[cells], tops)


def disk_footprint(radius: float, resolution: float) -> np.ndarray:
    """Boolean (2k+1, 2k+1) footprint of the cells whose centres lie within ``radius`` m of the centre cell's."""
    k = int(np.floor(radius / resolution + 1e-9))
    offsets = np.arange(-k, k + 1) * resolution
    return (offsets[:, None] ** 2 + offsets[None, :] ** 2) <= radius**2 + 1e-12


def disk_minimum_at(values: np.ndarray, rows: np.ndarray, cols: np.ndarray, radius: float, resolution: float) -> np.ndarray:
    """The minimum of ``values`` (2D, +inf = none) over the disk of ``radius`` m around each cell
    (``rows[i]``, ``cols[i]``); beyond the array's edge counts as +inf. The same values as
    ``ndimage.minimum_filter`` with :func:`disk_footprint` read at those cells, computed only there."""
    fp = disk_footprint(radius, resolution)
    k = fp.shape[0] // 2
    dy, dx = np.nonzero(fp)
    padded = np.pad(values, k, mode="constant", constant_values=np.inf)
    return padded[rows[:, None] + dy[None, :], cols[:, None] + dx[None, :]].min(axis=1)


def relative_obstacle_map(
    map2: OccupancyGrid,
    top: np.ndarray,
    obstacle_rise: float,
    ground_radius: float,
    ground_z: float = 0.0,
) -> OccupancyGrid:
    """Map 1 from map 2 and the cell heights: OCCUPIED where a cell rises more than ``obstacle_rise`` m
    above the lowest known surface within ``ground_radius`` m (itself included), FREE where map 2 is
    free or the cell is climbable, UNKNOWN where map 2 is unknown.

    ``top`` (height, width) m: the cells' highest points (:class:`ElevationMap`), read on map 2's
    occupied cells; free cells stand at ``ground_z`` (m, the floor's height: the mapper's ground).
    An occupied cell without a height (no point recorded in it) counts as an obstacle.
    """
    occ2 = map2.grid
    if top.shape != occ2.shape:
        raise ValueError(f"heights have shape {top.shape}, map 2 has {occ2.shape}")
    occupied = occ2 == OCCUPIED
    surface = np.where(occupied, top, np.where(occ2 == FREE, np.float32(ground_z), np.nan)).astype(np.float32)
    no_height = occupied & np.isnan(surface)
    rows, cols = np.nonzero(occupied)
    lowest = disk_minimum_at(np.where(np.isnan(surface), np.inf, surface), rows, cols, ground_radius, map2.resolution)
    too_high = np.zeros(occ2.shape, dtype=bool)
    with np.errstate(invalid="ignore"):
        too_high[rows, cols] = (surface[rows, cols] - lowest) > obstacle_rise
    out = np.full(occ2.shape, FREE, dtype=np.int8)
    out[occ2 == UNKNOWN] = UNKNOWN
    out[too_high | no_height] = OCCUPIED
    return OccupancyGrid(map2.resolution, map2.width, map2.height, map2.origin, out.reshape(-1))
