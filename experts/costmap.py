"""Costmap: the original's costmap_2d static layer + inflation layer, in numpy/scipy.

World frame: x east, y north, metres. Cells and geometry follow
:class:`~awesomedog_gym.experts.occupancy_grid.OccupancyGrid` (``costs[row, col]``,
row along +y, col along +x, ``origin`` = world (x, y) of the lower-left corner
of cell (0, 0)).

Cost values (costmap_2d):

* ``FREE_SPACE`` 0, ``INSCRIBED_INFLATED_OBSTACLE`` 253, ``LETHAL_OBSTACLE`` 254,
  ``NO_INFORMATION`` 255; the inflated band holds 1..252.

Static layer: occupancy 100 -> 254, 0 -> 0, -1 -> 255.

Inflation (stack.md section 3), ``d`` = distance in metres between the cell's
centre and the centre of the nearest lethal cell
(``scipy.ndimage.distance_transform_edt``):

* ``d == 0`` -> 254; ``d <= inscribed_radius`` -> 253;
* ``d <= inflation_radius`` -> ``floor(252 * exp(-cost_scaling_factor * (d - inscribed_radius)))``;
* farther: untouched (the static value stays).

Merging the inflated cost into the static value is costmap_2d's
``InflationLayer::updateCosts``: a cell whose static value is 255 (unknown)
takes the inflated cost only when it is >= 253 (``inflate_unknown=False``, the
default and the original's) or > 0 (``inflate_unknown=True``); otherwise it stays
255. Every other cell gets ``max(static, inflated)``. So unknown cells inside
the 252 band stay 255; unknown cells within the inscribed radius become 253.

costmap_2d itself cuts the inflation at ``ceil(inflation_radius / resolution)``
cells (0.40 m for the original's 0.352 m at 0.05 m/cell); stack.md's rule
``d <= inflation_radius`` is the default here (``radius_mode="exact"``),
``radius_mode="ceil"`` reproduces costmap_2d's rounding.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal, Sequence

import numpy as np
from scipy.ndimage import distance_transform_edt

from awesomedog_gym.experts.occupancy_grid import FREE, OCCUPIED, UNKNOWN, OccupancyGrid
from awesomedog_gym.renamed import module_getattr

FREE_SPACE = 0
INSCRIBED_INFLATED_OBSTACLE = 253
LETHAL_OBSTACLE = 254
NO_INFORMATION = 255
MAX_INFLATED = 252  # INSCRIBED_INFLATED_OBSTACLE - 1

#: The original's footprint (metres, robot frame x forward, y left), as written in the report.
ORIGINAL_FOOTPRINT: tuple[tuple[float, float], ...] = ((-0.2, -0.2), (-0.2, 0.1), (0.2, 0.1), (0.2, -0.2))
ORIGINAL_INFLATION_RADIUS = 0.352
ORIGINAL_COST_SCALING_FACTOR = 0.0

_EPS = 1e-9


def _point_segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ab = b - a
    denom = np.einsum("ij,ij->i", ab, ab)
    t = np.where(denom > 0, np.einsum("ij,ij->i", p - a, ab) / np.where(denom > 0, denom, 1.0), 0.0)
    t = np.clip(t, 0.0, 1.0)
    closest = a + t[:, None] * ab
    return np.linalg.norm(p - closest, axis=1)


def pad_footprint(footprint: Sequence[Sequence[float]], padding: float) -> np.ndarray:
    """costmap_2d's ``padFootprint``: move every vertex ``padding`` metres outwards per axis sign."""
    fp = np.asarray(footprint, dtype=float).reshape(-1, 2)
    return fp + np.sign(fp) * padding


def footprint_inscribed_radius(footprint: Sequence[Sequence[float]] = ORIGINAL_FOOTPRINT) -> float:
    """Distance (m) from the footprint's origin to its nearest edge (costmap_2d's inscribed radius)."""
    fp = np.asarray(footprint, dtype=float).reshape(-1, 2)
    a, b = fp, np.roll(fp, -1, axis=0)
    return float(_point_segment_distance(np.zeros_like(a), a, b).min())


def footprint_circumscribed_radius(footprint: Sequence[Sequence[float]] = ORIGINAL_FOOTPRINT) -> float:
    """Distance (m) from the footprint's origin to its farthest vertex."""
    fp = np.asarray(footprint, dtype=float).reshape(-1, 2)
    return float(np.linalg.norm(fp, axis=1).max())


@dataclass
class Costmap:
    """A costmap_2d-style cost grid in the world frame.

    ``costs``: uint8 (height, width), ``costs[row, col]``; geometry as
    :class:`OccupancyGrid` (``resolution`` m/cell, ``origin`` world (x, y) of the
    lower-left corner of cell (0, 0)).
    """

    resolution: float
    width: int
    height: int
    origin: tuple[float, float]
    costs: np.ndarray = field(repr=False)
    inscribed_radius: float = 0.0
    inflation_radius: float = 0.0

    def __post_init__(self) -> None:
        self.costs = np.asarray(self.costs, dtype=np.uint8).reshape(self.height, self.width)
        self.origin = (float(self.origin[0]), float(self.origin[1]))

    # Geometry is OccupancyGrid's (it only reads origin / resolution / width / height).
    def world_to_cell(self, x: np.ndarray | float, y: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        """(col, row) integer cells containing world points (may lie outside the map)."""
        return OccupancyGrid.world_to_cell(self, x, y)  # type: ignore[arg-type]

    def cell_to_world(self, col: np.ndarray | int, row: np.ndarray | int) -> tuple[np.ndarray, np.ndarray]:
        """World (x, y) of cell centres."""
        return OccupancyGrid.cell_to_world(self, col, row)  # type: ignore[arg-type]

    def in_bounds(self, col: np.ndarray | int, row: np.ndarray | int) -> np.ndarray:
        col, row = np.asarray(col), np.asarray(row)
        return (col >= 0) & (col < self.width) & (row >= 0) & (row < self.height)

    def contains(self, x: float, y: float) -> bool:
        """True when world point (x, y) lies on the map."""
        col, row = self.world_to_cell(x, y)
        return bool(self.in_bounds(col, row))

    def cost_at(self, x: np.ndarray | float, y: np.ndarray | float) -> np.ndarray:
        """Costs at world points; ``NO_INFORMATION`` (255) outside the map."""
        col, row = self.world_to_cell(x, y)
        col, row = np.atleast_1d(col), np.atleast_1d(row)
        inside = self.in_bounds(col, row)
        out = np.full(col.shape, NO_INFORMATION, dtype=np.uint8)
        out[inside] = self.costs[row[inside], col[inside]]
        return out if (np.ndim(x) or np.ndim(y)) else out[0]

    def to_rgb(self) -> np.ndarray:
        """(height, width, 3) uint8 image, north up: free white, band shaded, >=253 black, unknown blue-grey."""
        c = self.costs.astype(np.int32)
        g = np.where(c <= MAX_INFLATED, 255 - (c * 200) // MAX_INFLATED, 0).astype(np.uint8)
        img = np.repeat(g[:, :, None], 3, axis=2)
        img[c == NO_INFORMATION] = (110, 110, 140)
        return img[::-1]


def static_layer(grid: OccupancyGrid) -> np.ndarray:
    """costmap_2d's static layer of an occupancy grid: 100 -> 254, 0 -> 0, -1 -> 255 (uint8, (height, width)).

    Other values (the OccupancyGrid's probability range 1..99, never produced by
    the projected map) are lethal when >= 50 (costmap_2d's default threshold 65 is
    not needed for 0/100/-1 maps), free otherwise.
    """
    g = grid.grid
    out = np.where(g == UNKNOWN, NO_INFORMATION, np.where(g >= 50, LETHAL_OBSTACLE, FREE_SPACE))
    out[g == OCCUPIED] = LETHAL_OBSTACLE
    out[g == FREE] = FREE_SPACE
    return out.astype(np.uint8)


def inflation_costs(
    distance_m: np.ndarray,
    inscribed: float,
    inflation_radius: float,
    cost_scaling_factor: float,
) -> np.ndarray:
    """Inflated cost (uint8) for distances (m) to the nearest lethal cell; 0 beyond the radius."""
    d = np.asarray(distance_m, dtype=float)
    with np.errstate(over="ignore"):
        band = np.floor(MAX_INFLATED * np.exp(-cost_scaling_factor * (d - inscribed)))
    cost = np.where(d <= inflation_radius + _EPS, band, 0.0)
    cost = np.where(d <= inscribed + _EPS, INSCRIBED_INFLATED_OBSTACLE, cost)
    cost = np.where(d <= _EPS, LETHAL_OBSTACLE, cost)
    return np.clip(cost, 0, LETHAL_OBSTACLE).astype(np.uint8)


def build_costmap(
    grid: OccupancyGrid,
    inflation_radius: float = ORIGINAL_INFLATION_RADIUS,
    cost_scaling_factor: float = ORIGINAL_COST_SCALING_FACTOR,
    inscribed_radius: float | None = None,
    footprint: Sequence[Sequence[float]] = ORIGINAL_FOOTPRINT,
    footprint_padding: float = 0.0,
    inflate_unknown: bool = False,
    radius_mode: Literal["exact", "ceil"] = "exact",
) -> Costmap:
    """Static layer + inflation of ``grid`` (see the module docstring for the rules).

    Args:
        inflation_radius: metres; cells farther than this from a lethal cell keep their static value.
        cost_scaling_factor: 1/m; 0 makes the whole band cost 252 (the original).
        inscribed_radius: metres; None = from ``footprint`` (0.1 m for the original's), after
            ``footprint_padding`` (costmap_2d's default padding is 0.01 m; 0 here).
        inflate_unknown: costmap_2d's flag: unknown cells also take band costs (> 0).
        radius_mode: "exact" (d <= inflation_radius, stack.md) or "ceil"
            (d <= ceil(inflation_radius / resolution) cells, costmap_2d).
    """
    if inscribed_radius is None:
        inscribed = footprint_inscribed_radius(pad_footprint(footprint, footprint_padding))
    else:
        inscribed = float(inscribed_radius)
    res = float(grid.resolution)
    radius = float(inflation_radius)
    if radius_mode == "ceil":
        radius = max(0.0, np.ceil(radius / res - 1e-9)) * res
    elif radius_mode != "exact":
        raise ValueError(f"radius_mode must be 'exact' or 'ceil', got {radius_mode!r}")

    static = static_layer(grid)
    costs = static.copy()
    lethal = static == LETHAL_OBSTACLE
    if lethal.any() and radius > 0:
        # EDT in cell units (exact integer offsets), then metres: d between cell centres.
        d = distance_transform_edt(~lethal) * res
        inflated = inflation_costs(d, inscribed, radius, cost_scaling_factor)
        unknown = static == NO_INFORMATION
        threshold = FREE_SPACE + 1 if inflate_unknown else INSCRIBED_INFLATED_OBSTACLE
        take_unknown = unknown & (inflated >= threshold)
        costs = np.where(unknown, np.where(take_unknown, inflated, static), np.maximum(static, inflated))
    return Costmap(
        resolution=res,
        width=grid.width,
        height=grid.height,
        origin=grid.origin,
        costs=costs.astype(np.uint8),
        inscribed_radius=inscribed,
        inflation_radius=radius,
    )


def passes_near_obstacle(costmap: Costmap, points: np.ndarray, clearance: float, cost_scaling_factor: float) -> bool:
    """Whether any of the world points ``(n, 2)`` (m) lies within ``clearance`` m of a lethal cell,
    read from the costmap's inflation costs (built with ``cost_scaling_factor``): a cost at least
    that of ``clearance``, or any inflated cost when ``clearance`` is beyond the inflation radius.
    Points on unknown cells or off the map do not count."""
    points = np.asarray(points, dtype=float).reshape(-1, 2)
    costs = costmap.cost_at(points[:, 0], points[:, 1])
    costs = costs[costs != NO_INFORMATION]
    if not len(costs):
        return False
    threshold = inflation_costs(
        np.array(float(clearance)), costmap.inscribed_radius, costmap.inflation_radius, cost_scaling_factor
    )
    return bool(int(costs.max()) >= max(int(threshold), FREE_SPACE + 1))


__getattr__ = module_getattr(
    __name__,
    {
        "SEED_FOOTPRINT": "ORIGINAL_FOOTPRINT",
        "SEED_INFLATION_RADIUS": "ORIGINAL_INFLATION_RADIUS",
        "SEED_COST_SCALING_FACTOR": "ORIGINAL_COST_SCALING_FACTOR",
    },
    globals(),
)
