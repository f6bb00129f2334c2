"""Pose correction for drifting odometry: the floor's height, then the cones as landmarks.

The pose observation drifts (Parkour-v0's ``odometry_noise``, ``odometry_yaw_noise``,
``odometry_z_noise``): a cloud inserted at the drifted pose smears the cones and closes the
corridors. :class:`Registration` keeps a correction (offsets added to the odometry's x, y, z and
yaw) and refines it on every depth frame, before the frame is inserted into the voxel map:

- **z from the floor** (:func:`fit_floor_height`): the course's floor is flat at world z = 0, so
  the height of the lowest large horizontal plane in the frame's near field is the z error
  (octomap_server fits the ground plane rather than trusting the pose's z). Roll and pitch
  come from gravity, which the odometry does not drift, so only the plane's height is fitted.
  Where no floor is in view (on an obstacle's top), the frame's horizontal surfaces are
  compared with those seen before (:class:`HeightMap`).
- **x, y, yaw from the cones** (a 2D landmark scan matcher): the frame's points on steep
  surfaces (:func:`image_normals`) are grouped into blobs on a grid (:class:`BlobGrid`); a blob
  whose points lie on a traffic cone's surface (:func:`fit_cone`: the cone's known radius at
  each height, ``Track.cone_shape``) gives that cone's centre to a millimetre even from the half
  the camera sees. The centres are matched to the cones mapped before (:class:`ConeMap`) and
  the planar rigid motion that best aligns them (:func:`align_se2`, weighted least squares) is
  the frame's correction.
  A cone's fit does not depend on which side of it the camera sees (docs/experiments/drift-registration
  for the scan-to-map ICP measured against it).

Two estimates are kept: the *internal* one, updated on every frame (the cone map is built at
it), and the *published* one that the mapper and the controller use, moved to the internal one
only when they differ by more than a dead band derived from the map resolution (a cell; the
yaw that moves a point at the match range by a cell; for z half the ground filter's tolerance).
Below the dead band a correction would move a point by less than the map's quantisation; with
exact odometry the published correction stays zero (the registration's own drift stays inside
the dead band), and the expert's laps are the same, bit for bit. A sanity gate refuses a frame's correction larger
than the drift the odometry can have built up since the last accepted one
(``max_drift_rate`` times the distance travelled, plus the dead band).

World frame: x east, y north, z up, metres; yaw rad, 0 along +x, counter-clockwise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from scipy import ndimage

from awesomedog_gym.track import ConeShape
from awesomedog_gym.world import CONE_SIDES

#: m: the lowest ground the floor estimate may confuse with the floor: the generator's lowest
#: step (``course_gen.DIFFICULTIES['easy'].step_height[0]``) stands this far above the floor.
LOWEST_OBSTACLE = 0.03

#: m: the farthest a fitted cone is matched to a mapped one: below half the 0.375 m between
#: neighbouring cones along a row (course.md), so a cone never matches its neighbour.
MAX_MATCH_DISTANCE = 0.15

#: m: the farthest the dog can walk on an obstacle's top: the generator's longest obstacle along
#: the route (``course_gen`` step and stair depths, at most 1.4 m) plus the trunk's 0.5 m length.
#: Without a floor fit for longer, the dog stands on the floor, the lowest plane in view.
LONGEST_ON_OBSTACLE = 1.9


@dataclass(frozen=True)
class RegistrationConfig:
    """The floor fit and the cone scan matcher (``method="none"``: trust the odometry, as before)."""

    method: Literal["cones", "none"] = "cones"
    """"cones": the floor fit corrects z and the cones x, y and yaw before each frame is inserted;
    "none": the odometry's pose goes to the map as it is (the original stack)."""
    max_drift_rate: float = 0.05
    """m per m travelled: the most position (and height) drift the gate lets a frame's correction
    explain. Above the 0.03 m/m the README measures the expert under, so a true correction passes;
    far below a wrong match (a cone matched to its neighbour 0.375 m along the row)."""
    max_yaw_drift_rate: float = 0.02
    """rad per m travelled: the most yaw drift the gate lets a frame's correction explain (about
    1 degree per metre: the yaw that moves a cone 2.5 m away by the 0.05 m/m position drift)."""
    dead_band_cells: float = 1.0
    """Map cells: the published x, y correction moves only when the internal one differs from it
    by more (one cell: a smaller move shifts a point by less than the map's own quantisation; the
    drift the cone registration itself builds up on exact poses, about 1 mm per metre, stays
    inside it over a lap, so exact odometry leaves the expert's laps as they were); the yaw dead
    band is the angle that moves a point at ``match_range`` by as much."""
    match_range: float = 2.5
    """m: cones farther from the trunk are not fitted. At the 120x90 image's 45 px focal length a
    cone 2.5 m away spans 2-3 columns and about 9 points on its side, the fewest a fit takes."""
    cluster_cells: float = 0.5
    """Map cells: the grid the frame's steep points are grouped on (2.5 cm): finer than the
    0.2 m between two cones' bases (0.375 m apart, 0.145 m wide), coarser than the 5.6 cm between
    a cone's points at the match range along the diagonal of two cells."""
    min_cone_points: int = 9
    """Fewest points of a blob for a cone fit (a cone at the match range, see ``match_range``)."""
    max_cone_rms: float = 0.005
    """m: a blob is a cone when its points lie this close to the cone's surface, rms: the model is
    the world's 16-sided cone and the ray-cast depth exact up to float32 rounding, so a cone fits
    to well under a millimetre where its base is known, a few with a fitted base; a box's face or
    a wall fits far worse."""
    max_correspondence_cells: float = 2.0
    """Map cells: a fitted cone matches a mapped one this close (0.1 m): more than the internal
    estimate's error and a frame's drift together, less than half the 0.375 m between
    neighbouring cones (growing with the drift possible while no frame registers, up to
    :data:`MAX_MATCH_DISTANCE`)."""
    cone_sigma: float = 0.003
    """m: the error of one cone's fitted centre at best (a cone's fit is no more precise than this
    whatever its points say; measured 1-4 mm against the true cones on train-medium, exact poses).
    A matched pair (a fit and its mapped cone) farther than 3 sigma of both from the frame's
    alignment is a mismatch, left out of it."""
    min_cones: int = 2
    """Fewest matched cones for a correction (two fix x, y and yaw; with one, a mis-fit blob alone
    would move the pose)."""
    floor_near_field: float = 2.0
    """m: floor points within this distance of the trunk are fitted (the floor the dog is about to
    walk on, seen densely: at 2 m a pixel row of the 90 deg camera is 4 cm of floor)."""
    floor_bin: float = 0.01
    """m: the height histogram's bin, the ground filter's tolerance (``MapperConfig.ground_tolerance``):
    the exact depth of the ray-cast camera puts all of a flat floor's points in one or two bins."""
    floor_min_points: int = 100
    """Fewest points in the floor's bin for a plane: a 0.3 x 0.3 m floor patch 1.5 m away (about
    9 x 9 px); a ramp (4 degrees and steeper) spreads over many bins and never fills one so."""
    floor_dead_band: float = 0.005
    """m: the published z correction moves only when the internal one differs by more: half the
    ground filter's 0.01 m tolerance, so floor points stay filtered as ground either way."""

    def __post_init__(self) -> None:
        for name in (
            "max_drift_rate",
            "max_yaw_drift_rate",
            "dead_band_cells",
            "match_range",
            "cluster_cells",
            "max_cone_rms",
            "cone_sigma",
            "max_correspondence_cells",
            "floor_near_field",
            "floor_bin",
            "floor_dead_band",
        ):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"registration.{name} must be a finite number >= 0, got {value}")
        for name in ("match_range", "cluster_cells", "cone_sigma", "max_correspondence_cells", "floor_near_field", "floor_bin"):
            if getattr(self, name) <= 0:
                raise ValueError(f"registration.{name} must be > 0, got {getattr(self, name)}")
        for name in ("min_cone_points", "min_cones", "floor_min_points"):
            value = getattr(self, name)
            if int(value) != value or value < 1:
                raise ValueError(f"registration.{name} must be a whole number >= 1, got {value}")


@dataclass(frozen=True)
class PoseCorrection:
    """Offsets added to the odometry's pose: position (m, world frame) and yaw (rad)."""

    dx: float = 0.0
    dy: float = 0.0
    dz: float = 0.0
    dyaw: float = 0.0

    @property
    def is_zero(self) -> bool:
        return self.dx == 0.0 and self.dy == 0.0 and self.dz == 0.0 and self.dyaw == 0.0

    def as_array(self) -> np.ndarray:
        """(dx, dy, dz, dyaw)."""
        return np.array([self.dx, self.dy, self.dz, self.dyaw])


@dataclass(frozen=True)
class Se2Estimate:
    """A planar rigid motion: rotate by ``dyaw`` (rad) about a centre, then translate by (dx, dy) (m)."""

    dx: float
    dy: float
    dyaw: float
    matches: int  # cones it was fitted to


@dataclass(frozen=True)
class ConeFit:
    """Fitted cones of one frame: centres (K, 2) m in the plane, points per cone (K,), rms (K,) m,
    the centres' variances (K,) m^2."""

    centres: np.ndarray
    points: np.ndarray
    rms: np.ndarray
    variance: np.ndarray

    @property
    def weights(self) -> np.ndarray:
        """(K,) 1 / m^2: inverse variances, how much each cone counts."""
        return 1.0 / self.variance


# ----------------------------------------------------------------- pure algorithms
def rotate_about(points_xy: np.ndarray, centre_xy: np.ndarray, angle: float) -> np.ndarray:
    """(N, 2) points rotated by ``angle`` rad (counter-clockwise) about ``centre_xy`` (2,)."""
    c, s = math.cos(angle), math.sin(angle)
    rel = points_xy - centre_xy
    return np.column_stack([c * rel[:, 0] - s * rel[:, 1], s * rel[:, 0] + c * rel[:, 1]]) + centre_xy


def apply_se2(points: np.ndarray, centre_xy: np.ndarray, dx: float, dy: float, dyaw: float) -> np.ndarray:
    """(N, 3) points with x, y rotated by ``dyaw`` about ``centre_xy`` then moved by (dx, dy); z kept."""
    out = np.array(points, dtype=float, copy=True)
    out[:, :2] = rotate_about(out[:, :2], np.asarray(centre_xy, dtype=float), dyaw) + (dx, dy)
    return out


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


def wrap_angle(angle: float) -> float:
    """``angle`` (rad) in [-pi, pi)."""
    return (angle + math.pi) % (2 * math.pi) - math.pi


class BlobGrid:
    """8-connected blobs of the cells (edge ``cell`` m) that hold one of ``points_xy`` (N, 2):
    ``labels`` (N,) the blob of each point, 0..; :meth:`label_of` looks other points up."""

    def __init__(self, points_xy: np.ndarray, cell: float) -> None:
        pts = np.asarray(points_xy, dtype=float).reshape(-1, 2)
        self.cell = float(cell)
        if len(pts) == 0:
            self.origin = np.zeros(2, dtype=np.int64)
            self.grid = np.zeros((1, 1), dtype=np.int64)
            self.labels = np.empty(0, dtype=np.int64)
            return
        keys = np.floor(pts / cell).astype(np.int64)
        self.origin = keys.min(axis=0)
        keys -= self.origin
        occupied = np.zeros(tuple(int(v) + 1 for v in keys.max(axis=0)), dtype=bool)
        occupied[keys[:, 0], keys[:, 1]] = True
        self.grid, _ = ndimage.label(occupied, structure=np.ones((3, 3), dtype=bool))
        self.labels = self.grid[keys[:, 0], keys[:, 1]].astype(np.int64) - 1

    def label_of(self, points_xy: np.ndarray) -> np.ndarray:
        """(M,) the blob whose cell holds each of ``points_xy`` (M, 2); -1 for a cell of no blob."""
        keys = np.floor(np.asarray(points_xy, dtype=float).reshape(-1, 2) / self.cell).astype(np.int64) - self.origin
        inside = np.all((keys >= 0) & (keys < self.grid.shape), axis=1)
        out = np.full(len(keys), -1, dtype=np.int64)
        out[inside] = self.grid[keys[inside, 0], keys[inside, 1]] - 1
        return out


def cone_radius(
    shape: ConeShape, height_above_base: np.ndarray, angle: np.ndarray | None = None, sides: int = CONE_SIDES
) -> np.ndarray:
    """The cone's radius (m) at ``height_above_base`` (m), linear from the base to the top, in the
    direction ``angle`` (rad, world frame) from its axis: the world builds it as a ``sides``-gon
    with a vertex along +x (:func:`awesomedog_gym.world.build_spec`); None: the vertices' radius."""
    rb, rt = shape.base_diameter / 2, shape.top_diameter / 2
    # np.minimum(np.maximum()) is np.clip's value, without its wrapper's cost on small arrays.
    h = np.minimum(np.maximum(np.asarray(height_above_base, dtype=float), 0.0), shape.height)
    radius = rb - (rb - rt) * h / shape.height
    if angle is None:
        return radius
    return polygon_radius(radius * apothem_ratio(sides), angle, sides)


def apothem_ratio(sides: int = CONE_SIDES) -> float:
    """A regular ``sides``-gon's apothem over its vertices' radius."""
    return math.cos(2 * math.pi / sides / 2)


def polygon_radius(apothem: np.ndarray, angle: np.ndarray, sides: int = CONE_SIDES) -> np.ndarray:
    """The distance (m) from a regular ``sides``-gon's centre to its side in the direction ``angle``
    (rad, world frame; a vertex along +x), from its ``apothem`` (m)."""
    sector = 2 * math.pi / sides
    return apothem / np.cos(np.mod(np.asarray(angle, dtype=float), sector) - sector / 2)


def fit_cones_batch(
    points: np.ndarray,
    starts: np.ndarray,
    base_z: np.ndarray,
    viewer_xy: np.ndarray,
    shape: ConeShape,
    sigma: float = 0.003,
    iterations: int = 10,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Centres (K, 2) m, rms (K,) m and the centres' variances (K,) m^2 (the trace of their
    covariance) of K cones ``shape`` at once, each fitted to its own points: cone k's are
    ``points[starts[k]:starts[k + 1]]`` (``points`` (N, 3) in blob order, ``starts`` (K,) the
    first index of each), standing at ``base_z[k]`` m (NaN: unknown, fitted too, started at its
    lowest point), all seen from ``viewer_xy`` (2,).

    Gauss-Newton on the distances from the axis minus the (polygonal, :func:`cone_radius`) radius
    at each point's height and bearing, started behind the points (the side seen faces the
    viewer); every cone steps until its step is under a micrometre (then it is held) or
    ``iterations`` have run, one vectorised pass over all points per iteration. The variance is
    the residual's (at least ``sigma`` m, the mesh's deviation from a round cone) through the
    fit's information, so a narrow arc or a free base counts for less. A cone whose normal
    equations are singular, or whose information is not positive definite at the end (its points
    fix no centre), gets rms and variance inf."""
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    starts = np.asarray(starts, dtype=np.int64).reshape(-1)
    k = len(starts)
    if k == 0:
        return np.empty((0, 2)), np.empty(0), np.empty(0)
    counts = np.diff(np.append(starts, len(pts)))
    blob = np.repeat(np.arange(k), counts)  # each point's cone
    xy, z = pts[:, :2], pts[:, 2]
    base = np.asarray(base_z, dtype=float).reshape(-1).copy()
    free = np.isnan(base)
    lowest = np.minimum.reduceat(z, starts)
    base[free] = lowest[free]
    free_pt = free[blob]
    slope = (shape.base_diameter - shape.top_diameter) / 2 / shape.height
    ratio = apothem_ratio()

    def sums(values: np.ndarray) -> np.ndarray:
        return np.add.reduceat(values, starts)

    mean = np.column_stack([sums(xy[:, 0]), sums(xy[:, 1])]) / counts[:, None]
    away = mean - np.asarray(viewer_xy, dtype=float)
    start_radius = cone_radius(shape, z - base[blob])  # m, each point's, at the starting base
    away_norm = np.maximum(np.hypot(away[:, 0], away[:, 1]), 1e-9)
    centre = mean + away / away_norm[:, None] * (sums(start_radius) / counts)[:, None]

    # On a known base each point's apothem (the radius at its height) is the same in every
    # iteration: only the free bases' points are measured again.
    fixed_apothem = start_radius * ratio
    any_free = bool(free.any())

    def residual(centre: np.ndarray, base: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Each point's residual (m) and its derivatives along the centre's x and y."""
        rel = xy - centre[blob]
        dist = np.maximum(np.sqrt(rel[:, 0] * rel[:, 0] + rel[:, 1] * rel[:, 1]), 1e-9)
        apothem = fixed_apothem
        if any_free:
            apothem = fixed_apothem.copy()
            apothem[free_pt] = cone_radius(shape, z[free_pt] - base[blob[free_pt]]) * ratio
        res = dist - polygon_radius(apothem, np.arctan2(rel[:, 1], rel[:, 0]))
        return res, -rel[:, 0] / dist, -rel[:, 1] / dist

    jb = np.where(free_pt, -slope, 0.0)  # the residual's derivative along a free base (0: known)

    def normal_equations(res: np.ndarray, jx: np.ndarray, jy: np.ndarray) -> tuple[np.ndarray, ...]:
        """Per cone (K,) the information J^T J's entries xx, xy, xb, yy, yb, bb (a known base's
        bb is 1, its xb and yb 0: its step is 0) and J^T r's x, y, b."""
        terms = np.column_stack([jx * jx, jx * jy, jx * jb, jy * jy, jy * jb, jb * jb, jx * res, jy * res, jb * res])
        xx, xy, xb, yy, yb, bb, gx, gy, gb = np.add.reduceat(terms, starts, axis=0).T
        return xx, xy, xb, yy, yb, np.where(free, bb, 1.0), gx, gy, gb

    def inverse(
        xx: np.ndarray, xy: np.ndarray, xb: np.ndarray, yy: np.ndarray, yb: np.ndarray, bb: np.ndarray
    ) -> tuple[np.ndarray, tuple[np.ndarray, ...]]:
        """The symmetric 3x3 information's determinant and adjugate entries (the inverse times the
        determinant): closed form, one vectorised pass over the cones."""
        axx, axy, axb = yy * bb - yb * yb, xb * yb - xy * bb, xy * yb - xb * yy
        ayy, ayb, abb = xx * bb - xb * xb, xy * xb - xx * yb, xx * yy - xy * xy
        return xx * axx + xy * axy + xb * axb, (axx, axy, axb, ayy, ayb, abb)

    # A blob that is no cone may leave its normal equations near singular: its steps and variance
    # overflow to inf or NaN (no warning), and its rms or variance rejects it.
    with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
        active = np.ones(k, dtype=bool)
        singular = np.zeros(k, dtype=bool)
        for _ in range(iterations):
            res, jx, jy = residual(centre, base)
            *info, gx, gy, gb = normal_equations(res, jx, jy)
            det, (axx, axy, axb, ayy, ayb, abb) = inverse(*info)
            singular |= active & ~(np.abs(det) > 0)
            active &= ~singular
            if not active.any():
                break
            scale = np.where(active, -1.0 / np.where(active, det, 1.0), 0.0)  # held cones do not move
            step = (
                np.column_stack([axx * gx + axy * gy + axb * gb, axy * gx + ayy * gy + ayb * gb, axb * gx + ayb * gy + abb * gb])
                * scale[:, None]
            )
            centre = centre + step[:, :2]
            base = base + step[:, 2]
            active &= np.abs(step).max(axis=1) >= 1e-6
            if not active.any():
                break
        res, jx, jy = residual(centre, base)
        rms = np.sqrt(sums(res * res) / counts)
        xx, xy, xb, yy, yb, bb, _, _, _ = normal_equations(res, jx, jy)
        det, (axx, _, _, ayy, _, _) = inverse(xx, xy, xb, yy, yb, bb)
        # The information must be positive definite (Sylvester: its leading minors > 0), else the
        # points fix no centre: a rank-deficient one can come out of rounding with any sign.
        singular |= ~((xx > 0) & (xx * yy - xy * xy > 0) & (det > 0))
        sigma2 = np.maximum(rms, sigma) ** 2
        variance = (axx + ayy) / det * sigma2
        singular |= ~(variance > 0)  # rounding can pass the minors on a near-singular one
        variance[singular] = np.inf
        rms[singular] = np.inf
    return centre, rms, variance


def fit_cone(
    points: np.ndarray,
    base_z: float | None,
    viewer_xy: np.ndarray,
    shape: ConeShape,
    sigma: float = 0.003,
    iterations: int = 10,
) -> tuple[np.ndarray, float, float]:
    """Centre (2,) m, rms (m) and the centre's variance (m^2, the trace of its covariance) of the
    cone ``shape`` whose side holds ``points`` (N, 3), standing at ``base_z`` m (None: unknown,
    fitted too, started at the lowest point), seen from ``viewer_xy`` (2,): :func:`fit_cones_batch`
    for one cone."""
    centres, rms, variance = fit_cones_batch(
        points, np.zeros(1, dtype=np.int64), np.array([np.nan if base_z is None else base_z]), viewer_xy, shape, sigma, iterations
    )
    return centres[0], float(rms[0]), float(variance[0])


def fit_cones(
    steep: np.ndarray,
    viewer_xy: np.ndarray,
    shape: ConeShape,
    cell: float,
    min_points: int,
    max_rms: float,
    max_gap: float = LOWEST_OBSTACLE - 0.01,
    sigma: float = 0.003,
) -> ConeFit:
    """The standing cones among a frame's points on steep surfaces ``steep`` (N, 3).

    Blobs of ``steep`` (:class:`BlobGrid`) with ``min_points`` and more, no wider than a cone's
    base (plus a cell) and no higher than a cone, are fitted together (:func:`fit_cones_batch`): standing on the
    floor when their lowest point is within ``max_gap`` m of it, else on a base fitted too.
    Those within ``max_rms`` of the cone's surface are cones (``sigma``: :func:`fit_cones_batch`'s)."""
    empty = ConeFit(np.empty((0, 2)), np.empty(0, dtype=np.int64), np.empty(0), np.empty(0))
    if len(steep) == 0:
        return empty
    blobs = BlobGrid(steep[:, :2], cell)
    labels = blobs.labels
    counts = np.bincount(labels)
    lowest = np.full(len(counts), np.inf)
    highest = np.full(len(counts), -np.inf)
    np.minimum.at(lowest, labels, steep[:, 2])
    np.maximum.at(highest, labels, steep[:, 2])
    # A blob reaching down to the floor stands on it; any other's base is fitted (a cone seen
    # above an obstacle's edge may stand on it or on the floor behind it).
    known = lowest <= max_gap
    candidates = np.flatnonzero((counts >= min_points) & (highest <= np.where(known, 0.0, lowest) + shape.height + cell))
    width = (shape.base_diameter + cell) * math.sqrt(2)
    order = np.argsort(labels, kind="stable")
    sorted_pts = steep[order]
    bounds = np.concatenate([[0], np.cumsum(counts)])
    span_x = np.maximum.reduceat(sorted_pts[:, 0], bounds[:-1]) - np.minimum.reduceat(sorted_pts[:, 0], bounds[:-1])
    span_y = np.maximum.reduceat(sorted_pts[:, 1], bounds[:-1]) - np.minimum.reduceat(sorted_pts[:, 1], bounds[:-1])
    candidates = candidates[np.hypot(span_x[candidates], span_y[candidates]) <= width]
    if len(candidates) == 0:
        return empty
    # The candidates' points, blob after blob, and where each blob starts among them.
    chosen = np.zeros(len(counts), dtype=bool)
    chosen[candidates] = True
    take = chosen[labels[order]]
    starts = np.concatenate([[0], np.cumsum(counts[candidates])[:-1]])
    base_z = np.where(known[candidates], 0.0, np.nan)
    centres, rms, variance = fit_cones_batch(sorted_pts[take], starts, base_z, viewer_xy, shape, sigma)
    good = (rms <= max_rms) & np.isfinite(variance)
    if not good.any():
        return empty
    return ConeFit(centres[good], counts[candidates][good].astype(np.int64), rms[good], variance[good])


def align_se2(
    source: np.ndarray, target: np.ndarray, weights: np.ndarray, centre_xy: np.ndarray, max_yaw_sd: float = math.inf
) -> Se2Estimate:
    """The planar rigid motion about ``centre_xy`` taking ``source`` (N, 2) onto ``target`` (N, 2)
    in the weighted least-squares sense (closed form; ``weights`` (N,) inverse variances, 1/m^2).
    A translation only where the pairs' spread fixes the yaw worse than ``max_yaw_sd`` rad (its
    standard error is 1 / sqrt(sum of weight x squared distance from the weighted centroid):
    one pair, or cones close together)."""
    src, dst = np.asarray(source, dtype=float), np.asarray(target, dtype=float)
    w = np.asarray(weights, dtype=float)
    centre = np.asarray(centre_xy, dtype=float)
    cs, cd = (w @ src) / w.sum(), (w @ dst) / w.sum()
    a, b = src - cs, dst - cd
    spread = float(w @ (a[:, 0] * a[:, 0] + a[:, 1] * a[:, 1]))
    angle = 0.0
    if len(src) >= 2 and spread > 0 and 1.0 / math.sqrt(spread) <= max_yaw_sd:
        angle = math.atan2(float(w @ (a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0])), float(w @ (a[:, 0] * b[:, 0] + a[:, 1] * b[:, 1])))
    # p -> R (p - C) + C + d maps cs to cd: d = cd - C - R (cs - C).
    d = cd - rotate_about(cs[None], centre, angle)[0]
    return Se2Estimate(float(d[0]), float(d[1]), angle, len(src))


def align_consistent(
    source: np.ndarray,
    target: np.ndarray,
    weights: np.ndarray,
    centre_xy: np.ndarray,
    tolerance: float,
    max_yaw_sd: float = math.inf,
) -> Se2Estimate | None:
    """:func:`align_se2` on the pairs that agree (a cone matched to the wrong mapped one, a mapped
    cone placed wrong, a blob fitted as a cone that is none do not). A rigid motion keeps the
    distances between cones: the pair whose distances to the others differ most often by more
    than ``tolerance`` m between the frame and the map (summed over the others, beyond the
    tolerance) is dropped until none does; then, while
    the pair farthest from the fit is farther than ``tolerance``, it is dropped and the rest
    refitted. None when fewer than two pairs agree."""
    src, dst = np.asarray(source, dtype=float), np.asarray(target, dtype=float)
    ds = np.linalg.norm(src[:, None] - src[None], axis=2)
    dd = np.linalg.norm(dst[:, None] - dst[None], axis=2)
    excess = np.abs(ds - dd)
    excess[excess <= tolerance] = 0.0  # how far each pair's distances disagree beyond the tolerance
    keep = np.arange(len(src))
    while len(keep) >= 2:
        sub = excess[np.ix_(keep, keep)].sum(axis=1)
        if sub.max() == 0:
            break
        keep = np.delete(keep, int(sub.argmax()))
    while len(keep) >= 2:
        est = align_se2(src[keep], dst[keep], weights[keep], centre_xy, max_yaw_sd)
        moved = rotate_about(src[keep], np.asarray(centre_xy, dtype=float), est.dyaw) + (est.dx, est.dy)
        miss = np.linalg.norm(moved - dst[keep], axis=1)
        worst = int(miss.argmax())
        if miss[worst] <= tolerance:
            return est
        keep = np.delete(keep, worst)
    return None


class ConeMap:
    """The cones mapped so far: centres (M, 2) m, world frame, each the mean of its fits weighted
    by their inverse variances (``weights``, 1 / m^2)."""

    def __init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        self.centres = np.empty((0, 2))
        self.weights = np.empty(0)

    def __len__(self) -> int:
        return len(self.centres)

    def near(self, centre_xy: np.ndarray, radius: float) -> np.ndarray:
        """Indices of the mapped cones within ``radius`` m of ``centre_xy`` (2,)."""
        return np.flatnonzero(np.linalg.norm(self.centres - np.asarray(centre_xy, dtype=float), axis=1) <= radius)

    def match(self, centres: np.ndarray, max_distance: float) -> np.ndarray:
        """(K,) index of the mapped cone nearest each of ``centres`` (K, 2) within ``max_distance`` m, -1: none."""
        if len(self.centres) == 0 or len(centres) == 0:
            return np.full(len(centres), -1, dtype=np.int64)
        d = np.linalg.norm(centres[:, None, :] - self.centres[None, :, :], axis=2)
        best = d.argmin(axis=1)
        return np.where(d[np.arange(len(centres)), best] <= max_distance, best, -1)

    def update(self, centres: np.ndarray, weights: np.ndarray, matched: np.ndarray, new_min_distance: float) -> None:
        """Fold matched fits into their cones (weighted mean); add unmatched ones farther than
        ``new_min_distance`` m from every mapped cone (nearer ones are ambiguous: left out)."""
        for i in np.flatnonzero(matched >= 0):
            j = matched[i]
            total = self.weights[j] + weights[i]
            self.centres[j] = (self.centres[j] * self.weights[j] + centres[i] * weights[i]) / total
            self.weights[j] = total
        new = np.flatnonzero(matched < 0)
        if len(new) == 0:
            return
        if len(self.centres):
            d = np.linalg.norm(centres[new, None, :] - self.centres[None, :, :], axis=2).min(axis=1)
            new = new[d > new_min_distance]
        self.centres = np.concatenate([self.centres, centres[new]])
        self.weights = np.concatenate([self.weights, weights[new].astype(float)])


#: A surface whose normal is within this of vertical is horizontal (2 degrees: half the gentlest
#: ramp the generator makes, ``course_gen.DIFFICULTIES['easy'].ramp_deg[0]`` = 4): the floor and the
#: obstacles' tops, not a ramp nor a face. The ray-cast depth is exact, so a plane's normals are too.
HORIZONTAL_NORMAL_Z = math.cos(math.radians(2.0))

#: A surface whose normal's vertical part is below this is steep (steeper than 45 degrees): a
#: cone's side (73 degrees), a box's face; not the floor, a step's top or a ramp (12 at most).
STEEP_NORMAL_Z = math.cos(math.radians(45.0))


# ------------------------------------------------------------------- the stage part
class Registration:
    """Keeps the pose correction of one lap (see the module docstring).

    ``resolution``: the map's cell (m), from which the dead bands and distances follow;
    ``ground_tolerance``: the ground filter's (m): points higher above the fitted floor are
    not floor; ``cone``: the track's traffic cone (``Track.cone_shape``).
    """

    def __init__(
        self, config: RegistrationConfig, resolution: float, ground_tolerance: float, cone: ConeShape = ConeShape()
    ) -> None:
        self.config = config
        self.resolution = float(resolution)
        self.ground_tolerance = float(ground_tolerance)
        self.cone = cone
        c = config
        self.dead_band = c.dead_band_cells * self.resolution
        self.yaw_dead_band = self.dead_band / c.match_range
        self.max_distance = c.max_correspondence_cells * self.resolution
        self.cones = ConeMap()
        self.heights = HeightMap(self.resolution, c.floor_bin)
        self.reset()

    @property
    def enabled(self) -> bool:
        return self.config.method != "none"

    def reset(self) -> None:
        """Forget the correction, the cone map and the distances travelled."""
        self.cones.reset()
        self.heights.reset()
        self.correction = PoseCorrection()  # published: what the mapper and the controller use
        self._internal = np.zeros(4)  # dx, dy, dz, dyaw: the best estimate, updated every frame
        self._last_xy: np.ndarray | None = None  # odometry x, y at the last frame
        self._since_xy = 0.0  # m travelled (odometry) since the last accepted x, y, yaw correction
        self._since_floor = 0.0  # m travelled since the last accepted floor fit
        self.frames = 0
        self.rejected = 0  # frames whose correction the gate refused
        self.last_estimate: Se2Estimate | None = None
        self.last_fit: ConeFit | None = None
        self.last_floor: float | None = None  # m: the last frame's fitted floor (its own frame), None if none

    # ---------------------------------------------------------------- poses
    @property
    def internal(self) -> PoseCorrection:
        """The best estimate of the correction (updated on every frame; the cone map is built at it)."""
        return PoseCorrection(*(float(v) for v in self._internal))

    def corrected_pose(self, x: float, y: float, z: float, yaw: float) -> tuple[float, float, float, float]:
        """The odometry pose with the published correction added (unchanged, bit for bit, when it is zero)."""
        c = self.correction
        if c.is_zero:
            return x, y, z, yaw
        return x + c.dx, y + c.dy, z + c.dz, wrap_angle(yaw + c.dyaw)

    def corrected_body(self, position: np.ndarray, rotation: np.ndarray, internal: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """Trunk position (3,) and rotation (3, 3) with the published (or ``internal``) correction
        (the inputs themselves when it is zero)."""
        d = self._internal if internal else self.correction.as_array()
        if not np.any(d):
            return position, rotation
        c, s = math.cos(d[3]), math.sin(d[3])
        rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        return np.asarray(position, dtype=float) + d[:3], rz @ rotation

    # ------------------------------------------------------------ per frame
    def register(self, points: np.ndarray, normals: np.ndarray, odom_position: np.ndarray) -> PoseCorrection:
        """Refine the correction with one frame; returns the published correction (moved to the
        internal estimate where they differ by more than the dead band).

        ``points`` (N, 3): the frame seen from the odometry pose with the *internal* correction
        (:meth:`corrected_body` with ``internal=True``), ``normals`` (N, 3) their surface normals
        (:func:`image_normals`; NaN: none); ``odom_position`` (3,): the odometry's trunk position, m."""
        c = self.config
        self.frames += 1
        odom_xy = np.asarray(odom_position, dtype=float)[:2]
        if self._last_xy is not None:
            step = float(np.linalg.norm(odom_xy - self._last_xy))
            self._since_xy += step
            self._since_floor += step
        self._last_xy = odom_xy.copy()
        centre = odom_xy + self._internal[:2]  # the trunk, as the internal estimate has it
        pts = np.asarray(points, dtype=float)

        nz = np.asarray(normals, dtype=float)[:, 2]
        with np.errstate(invalid="ignore"):
            flat = np.abs(nz) >= HORIZONTAL_NORMAL_Z
            steep = np.abs(nz) < STEEP_NORMAL_Z
        floor = self._fit_floor(pts[flat], centre)
        if floor is None:  # no floor in view (on an obstacle): the surfaces seen before, then
            floor = self._fit_heights(pts[flat], centre)
        if floor is not None:
            self._internal[2] -= floor
            self._since_floor = 0.0
            pts = pts - np.array([0.0, 0.0, floor])
        self.heights.insert(pts[flat & self._near(pts, centre, c.floor_near_field)])

        rel = pts[:, :2] - centre
        steep &= (pts[:, 2] > self.ground_tolerance) & (np.einsum("ij,ij->i", rel, rel) <= c.match_range * c.match_range)
        cell = c.cluster_cells * self.resolution
        fit = fit_cones(pts[steep], centre, self.cone, cell, c.min_cone_points, c.max_cone_rms, sigma=c.cone_sigma)
        self.last_fit = fit
        self.last_estimate = None
        # The match distance grows with the drift possible since the last registered frame, up to
        # below half the 0.375 m between neighbouring cones.
        reach = min(self.max_distance + c.max_drift_rate * self._since_xy, MAX_MATCH_DISTANCE)
        matched = self.cones.match(fit.centres, reach)
        centres = fit.centres
        ok = matched >= 0
        refused = False
        if int(ok.sum()) >= c.min_cones:
            tolerance = 3.0 * math.sqrt(2.0) * c.cone_sigma  # 3 sigma of a fit and of its mapped cone
            # The yaw only where the cones fix it to a third of its dead band (else x, y alone).
            est = align_consistent(
                centres[ok], self.cones.centres[matched[ok]], fit.weights[ok], centre, tolerance, self.yaw_dead_band / 3.0
            )
            self.last_estimate = est
            if est is not None and est.matches < c.min_cones:
                est = None
            if est is not None and self._passes_gate(est):
                # The motion rotates about the trunk, so the trunk moves by (dx, dy) only.
                self._internal[:2] += (est.dx, est.dy)
                self._internal[3] = wrap_angle(self._internal[3] + est.dyaw)
                centres = rotate_about(centres, centre, est.dyaw) + (est.dx, est.dy)
                self._since_xy = 0.0
            elif est is not None:
                self.rejected += 1
                refused = True
        # The frame's cones go into the map at the pose it has (registered, or the odometry's where
        # too few cones matched: new ground); a refused frame's may be misplaced: left out.
        if not refused:
            self.cones.update(centres, fit.weights, self.cones.match(centres, reach), 2 * reach)
        self._publish()
        return self.correction

    def _fit_floor(self, points: np.ndarray, centre_xy: np.ndarray) -> float | None:
        """The frame's floor height (m, about 0 when the internal z is right) among its points on
        horizontal surfaces ``points`` (N, 3) (:data:`HORIZONTAL_NORMAL_Z`), searched from the
        drift possible since the last fit below, and above up to below the lowest obstacle (nothing
        lies below the floor; an obstacle's top is not taken for it), or as far as below once the
        dog has walked farther than it can on an obstacle (:data:`LONGEST_ON_OBSTACLE`)."""
        c = self.config
        drift = c.floor_dead_band + c.floor_bin + c.max_drift_rate * self._since_floor
        up = drift if self._since_floor > LONGEST_ON_OBSTACLE else min(drift, LOWEST_OBSTACLE - c.floor_bin)
        # fit_floor_height's window is symmetric about its expected height: centre it between the bounds.
        floor = fit_floor_height(
            points, centre_xy, (up - drift) / 2.0, (up + drift) / 2.0, c.floor_near_field, c.floor_bin, c.floor_min_points
        )
        self.last_floor = floor
        return floor

    def _fit_heights(self, points: np.ndarray, centre_xy: np.ndarray) -> float | None:
        """The frame's height offset (m) against the horizontal surfaces mapped before (the median
        difference over its points on them within the near field), if enough of them were seen
        before and the offset fits the drift possible since the last fit; else None."""
        c = self.config
        near = points[self._near(points, centre_xy, c.floor_near_field)]
        diff = near[:, 2] - self.heights.heights(near)
        diff = diff[np.isfinite(diff)]
        if len(diff) < c.floor_min_points:
            return None
        offset = float(np.median(diff))
        bound = c.floor_dead_band + c.floor_bin + c.max_drift_rate * self._since_floor
        return offset if abs(offset) <= bound else None

    @staticmethod
    def _near(points: np.ndarray, centre_xy: np.ndarray, radius: float) -> np.ndarray:
        rel = points[:, :2] - centre_xy
        return np.einsum("ij,ij->i", rel, rel) <= radius * radius

    def _passes_gate(self, est: Se2Estimate) -> bool:
        """Whether the frame's correction fits the drift possible since the last accepted one."""
        c = self.config
        bound_xy = self.dead_band + c.max_drift_rate * self._since_xy
        bound_yaw = self.yaw_dead_band + c.max_yaw_drift_rate * self._since_xy
        return math.hypot(est.dx, est.dy) <= bound_xy and abs(est.dyaw) <= bound_yaw

    def _publish(self) -> None:
        """Move the published correction to the internal one where they differ by more than the dead band."""
        p, i = self.correction, self._internal
        xy_off = math.hypot(i[0] - p.dx, i[1] - p.dy) > self.dead_band or abs(wrap_angle(i[3] - p.dyaw)) > self.yaw_dead_band
        z_off = abs(i[2] - p.dz) > self.config.floor_dead_band
        if not (xy_off or z_off):
            return
        self.correction = PoseCorrection(
            dx=float(i[0]) if xy_off else p.dx,
            dy=float(i[1]) if xy_off else p.dy,
            dz=float(i[2]) if z_off else p.dz,
            dyaw=float(i[3]) if xy_off else p.dyaw,
        )
