"""The 2D map type of the whole stack: a nav_msgs/OccupancyGrid in numpy.

Fields follow nav_msgs/OccupancyGrid: ``resolution`` (m/cell), ``width``
(columns, along +x), ``height`` (rows, along +y), ``origin`` (world x, y of the
lower-left corner of cell (row 0, col 0), metres) and row-major ``data``
(int8, 100 occupied, 0 free, -1 unknown, index = row * width + col).

World <-> cell conversion is the original's (``seed-awesomedog-report.txt`` 1.2):
``col = (x - origin_x) / res``, ``row = (y - origin_y) / res`` (truncated to
the cell that contains the point), ``index = row * width + col``.
Lookups outside the map answer ``UNKNOWN``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

OCCUPIED = 100
FREE = 0
UNKNOWN = -1


@dataclass
class OccupancyGrid:
    """A 2D occupancy grid in the world frame (x east, y north, metres)."""

    resolution: float
    width: int
    height: int
    origin: tuple[float, float] = (0.0, 0.0)
    data: np.ndarray = field(default=None)  # type: ignore[assignment]

    def __post_init__(self) -> None:
        if not (np.isfinite(self.resolution) and self.resolution > 0):
            raise ValueError(f"OccupancyGrid resolution must be > 0, got {self.resolution}")
        if self.width <= 0 or self.height <= 0:
            raise ValueError(f"OccupancyGrid size must be positive, got {self.width}x{self.height}")
        self.width = int(self.width)
        self.height = int(self.height)
        self.origin = (float(self.origin[0]), float(self.origin[1]))
        if self.data is None:
            self.data = np.full(self.width * self.height, UNKNOWN, dtype=np.int8)
        else:
            data = np.asarray(self.data, dtype=np.int8).reshape(-1)
            if data.size != self.width * self.height:
                raise ValueError(
                    f"OccupancyGrid data has {data.size} cells, expected "
                    f"{self.width} x {self.height} = {self.width * self.height}"
                )
            self.data = data

    # ------------------------------------------------------------------ views
    @property
    def grid(self) -> np.ndarray:
        """The data as a (height, width) array view: ``grid[row, col]``."""
        return self.data.reshape(self.height, self.width)

    @classmethod
    def from_bounds(
        cls, x_min: float, y_min: float, x_max: float, y_max: float, resolution: float, fill: int = UNKNOWN
    ) -> "OccupancyGrid":
        """A grid covering the world rectangle [x_min, x_max] x [y_min, y_max]."""
        width = int(np.ceil((x_max - x_min) / resolution - 1e-9))
        height = int(np.ceil((y_max - y_min) / resolution - 1e-9))
        grid = cls(resolution, width, height, (x_min, y_min))
        grid.data[:] = fill
        return grid

    def crop(self, x_min: float, y_min: float, x_max: float, y_max: float) -> "OccupancyGrid":
        """The sub-grid of whole cells covering [x_min, x_max] x [y_min, y_max], clipped to the map."""
        c0, r0 = (int(v) for v in self.world_to_cell(x_min, y_min))
        c1, r1 = (int(v) for v in self.world_to_cell(x_max, y_max))
        c0, r0 = max(c0, 0), max(r0, 0)
        c1, r1 = min(c1, self.width - 1), min(r1, self.height - 1)
        if c1 < c0 or r1 < r0:
            raise ValueError(f"crop [{x_min}, {x_max}] x [{y_min}, {y_max}] lies outside the map")
        sub = self.grid[r0 : r1 + 1, c0 : c1 + 1]
        origin = (self.origin[0] + c0 * self.resolution, self.origin[1] + r0 * self.resolution)
        return OccupancyGrid(self.resolution, sub.shape[1], sub.shape[0], origin, sub.copy())

    def copy(self) -> "OccupancyGrid":
        return OccupancyGrid(self.resolution, self.width, self.height, self.origin, self.data.copy())

    # ------------------------------------------------------------- conversion
    def world_to_cell(self, x: np.ndarray | float, y: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        """(col, row) integer cells of world points, the original's formulas (may lie outside)."""
        col = np.floor((np.asarray(x, dtype=float) - self.origin[0]) / self.resolution).astype(np.int64)
        row = np.floor((np.asarray(y, dtype=float) - self.origin[1]) / self.resolution).astype(np.int64)
        return col, row

    def cell_to_world(self, col: np.ndarray | int, row: np.ndarray | int) -> tuple[np.ndarray, np.ndarray]:
        """World (x, y) of cell centres."""
        x = self.origin[0] + (np.asarray(col, dtype=float) + 0.5) * self.resolution
        y = self.origin[1] + (np.asarray(row, dtype=float) + 0.5) * self.resolution
        return x, y

    def index(self, x: np.ndarray | float, y: np.ndarray | float) -> np.ndarray:
        """The original's 1D index ``row * width + col``; -1 for points outside the map."""
        col, row = self.world_to_cell(x, y)
        inside = (col >= 0) & (col < self.width) & (row >= 0) & (row < self.height)
        return np.where(inside, row * self.width + col, -1)

    def value_at(self, x: np.ndarray | float, y: np.ndarray | float) -> np.ndarray:
        """Occupancy values at world points; ``UNKNOWN`` outside the map."""
        idx = np.atleast_1d(self.index(x, y))
        values = np.full(idx.shape, UNKNOWN, dtype=np.int8)
        ok = idx >= 0
        values[ok] = self.data[idx[ok]]
        return values if np.ndim(x) or np.ndim(y) else values[0]

    def contains(self, x: float, y: float) -> bool:
        return bool(self.index(x, y) >= 0)

    # ----------------------------------------------------------------- output
    def to_rgb(self) -> np.ndarray:
        """(height, width, 3) uint8 image, north up: unknown grey, free white, occupied black."""
        grey = np.full(256, 128, dtype=np.uint8)  # indexed by the int8 cell value read as uint8
        grey[FREE] = 255
        grey[OCCUPIED] = 0
        g = grey[self.grid[::-1].view(np.uint8)]
        return np.repeat(g[:, :, None], 3, axis=2)

    def save_png(self, path: str | Path) -> Path:
        """Write the map as a PNG (one pixel per cell, north up)."""
        import matplotlib.image

        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(path.stem + ".tmp" + path.suffix)
        matplotlib.image.imsave(tmp, self.to_rgb())
        tmp.replace(path)
        return path
