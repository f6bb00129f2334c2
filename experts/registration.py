"""Pose correction for drifting odometry: the floor's height, then scan-to-map alignment.

The pose observation drifts (Parkour-v0's ``odometry_noise``, ``odometry_yaw_noise``,
``odometry_z_noise``): a cloud inserted at the drifted pose smears the cones and closes the
corridors. :class:`Registration` keeps a correction (offsets added to the odometry's x, y, z and
yaw) and refines it on every depth frame before the frame is inserted:

- **z from the floor** (:func:`fit_floor_height`): the course's floor is flat at world z = 0, so
  the height of the lowest large horizontal plane in the frame's near field is the z error
  (octomap_server fits the ground plane rather than trusting the pose's z). Roll and pitch
  come from gravity, which the odometry does not drift, so only the plane's height is fitted.
- **x, y, yaw by ICP** (:func:`icp_se2`, KISS-ICP's scheme in the plane): the frame's points
  above the floor (cones, obstacle faces) are matched to their nearest neighbours in a map of
  the points registered before (:class:`PointMap`, voxel-filtered as KISS-ICP's voxel hash
  map), and the 2D rigid motion minimising the robust (Geman-McClure) point-to-point error is
  solved in closed form, a few iterations.

Two estimates are kept: the *internal* one, updated on every frame (the point map is built at
it, so no drift creeps in), and the *published* one that the mapper and the controller use,
moved to the internal one only when they differ by more than a dead band derived from the map
resolution (half a cell; the yaw that moves a point at the match range by half a cell; for z
half the ground filter's tolerance). Below the dead band a correction would not change which
cell a point falls in by more than rounding; with exact odometry the published correction
stays exactly zero and the expert's laps are the same, bit for bit. A sanity gate refuses
a frame's correction larger than the drift the odometry can have built up since the last
accepted one (``max_drift_rate`` times the distance travelled, plus the dead band).

World frame: x east, y north, z up, metres; yaw rad, 0 along +x, counter-clockwise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from scipy.spatial import cKDTree

#: The lowest ground the floor estimate may confuse with the floor: the generator's lowest step
#: (``course_gen.LEVELS['easy'].step_height[0]``, 0.03 m) is this far above the floor.
LOWEST_OBSTACLE = 0.03


@dataclass(frozen=True)
class RegistrationConfig:
    """Scan-to-map registration and the floor fit (``method="none"``: trust the odometry, as before)."""

    method: Literal["icp", "none"] = "icp"
    """"icp": the floor fit corrects z and ICP corrects x, y and yaw before each frame is inserted;
    "none": the odometry's pose goes to the map as it is (the original stack)."""
    max_drift_rate: float = 0.05
    """m per m travelled: the most position (and height) drift the gate lets a frame's correction
    explain. Above the 0.03 m/m the README measures the expert under, so a true correction passes;
    far below what a wrong match (a cone 0.3-0.5 m along a row) would give over a frame's 0.2 m."""
    max_yaw_drift_rate: float = 0.02
    """rad per m travelled: the most yaw drift the gate lets a frame's correction explain (about
    1 degree per metre: the yaw a 0.05 m/m position drift amounts to at the 2.5 m match range)."""
    dead_band_cells: float = 0.5
    """Map cells: the published x, y correction moves only when the internal one differs from it
    by more (half a cell: a point then lands in its cell up to rounding); the yaw dead band is the
    angle that moves a point at ``match_range`` by as much."""
    match_range: float = 2.5
    """m: the frame's points farther from the trunk are neither matched nor added to the point map.
    At the 120x90 image's 45 px focal length a point 2.5 m away is 5.6 cm from its neighbour,
    about one map cell; farther, a cone gives too few points to match."""
    point_spacing_cells: float = 0.5
    """Map cells: the point map keeps one point per cube of this edge (KISS-ICP keeps a few per
    voxel): dense enough that the nearest map point of a cone's surface point lies within a
    quarter cell of the surface, sparse enough that a lap's map stays a few 10 000 points."""
    max_correspondence_cells: float = 2.0
    """Map cells: matches farther apart are outliers (new cones, occlusions). Twice a cell covers
    the dead band's half cell, the point spacing and a frame's drift, and stays below a cone's
    0.2 m base, so a point never matches the next cone."""
    min_matches: int = 30
    """Fewest matched points for a correction: a cone 2 m away gives about 30 points in the
    120x90 image; fewer (the map still empty at the start, a bare stretch) leave the pose as it is."""
    iterations: int = 10
    """Most ICP iterations per frame (it converges in 3-5 from the odometry's guess)."""
    floor_near_field: float = 2.0
    """m: floor points within this distance of the trunk are fitted (the floor the dog is about to
    walk on, seen densely: at 2 m a pixel row of the 90 deg camera is 4 cm of floor)."""
    floor_bin: float = 0.01
    """m: the height histogram's bin, the ground filter's tolerance (``MapperConfig.ground_tolerance``):
    the exact depth of the ray-cast camera puts all of a flat floor's points in one or two bins."""
    floor_min_points: int = 100
    """Fewest points in the floor's bin for a plane: a 0.3 x 0.3 m floor patch at 1.5 m
    (about 9 x 9 px); a ramp (at least 4 deg) spreads over many bins and never reaches it in one."""
    floor_dead_band: float = 0.005
    """m: the published z correction moves only when the internal one differs by more: half the
    ground filter's 0.01 m tolerance, so floor points stay filtered as ground either way."""

    def __post_init__(self) -> None:
        for name in (
            "max_drift_rate",
            "max_yaw_drift_rate",
            "dead_band_cells",
            "match_range",
            "point_spacing_cells",
            "max_correspondence_cells",
            "floor_near_field",
            "floor_bin",
            "floor_dead_band",
        ):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"registration.{name} must be a finite number >= 0, got {value}")
        for name in ("match_range", "point_spacing_cells", "max_correspondence_cells", "floor_near_field", "floor_bin"):
            if getattr(self, name) <= 0:
                raise ValueError(f"registration.{name} must be > 0, got {getattr(self, name)}")
        for name in ("min_matches", "iterations", "floor_min_points"):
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


@dataclass(frozen=True)
class Se2Estimate:
    """An ICP result: rotate by ``dyaw`` (rad) about ``centre``, then translate by (dx, dy) (m)."""

    dx: float
    dy: float
    dyaw: float
    matches: int
    rms: float  # m: the matched points' residual after alignment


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

    The points' heights are binned (``bin_size``, bins aligned on ``expected``); the floor is the
    lowest bin holding ``min_points`` (obstacles stand on the floor, so their flat tops are higher;
    a ramp's points spread over many bins); its height is the median of the points in it and its
    two neighbours (a plane lying on a bin edge)."""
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
    counts = np.bincount(bins)
    large = np.flatnonzero(counts >= min_points)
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
        ok = (np.linalg.norm(du, axis=-1) <= limit) & (np.linalg.norm(dv, axis=-1) <= limit)
        n = np.cross(du, dv)
        length = np.linalg.norm(n, axis=-1)
        ok &= length > 0
        n /= np.where(ok, length, 1.0)[..., None]
    n[~ok] = np.nan
    out[1:-1, 1:-1] = n
    return out


def icp_se2(
    source: np.ndarray,
    target: cKDTree,
    target_normals: np.ndarray,
    centre_xy: np.ndarray,
    max_distance: float,
    iterations: int,
    min_matches: int,
) -> Se2Estimate | None:
    """Align ``source`` (N, 3) to the points of the KD-tree ``target`` (normals ``target_normals``
    (M, 3)) by a planar rigid motion about ``centre_xy``: point-to-plane ICP with the normals'
    horizontal parts (a floor or a step's top constrains nothing in the plane; a cone's side or
    an obstacle's face constrains along its normal), Gauss-Newton, Geman-McClure weights of
    scale ``max_distance / 3`` as KISS-ICP's. Matches are nearest neighbours in 3D within
    ``max_distance`` m; the motion moves x, y only. None when fewer than ``min_matches`` match.
    A direction nothing constrains (a straight wall's length) keeps the odometry's guess."""
    centre = np.asarray(centre_xy, dtype=float)
    src = np.asarray(source, dtype=float)
    if len(src) < min_matches or target.n == 0:
        return None
    data = target.data
    kernel = max_distance / 3.0
    dx = dy = dyaw = 0.0
    matches, rms = 0, math.inf
    for _ in range(iterations):
        moved = apply_se2(src, centre, dx, dy, dyaw)
        dist, idx = target.query(moved, k=1, distance_upper_bound=max_distance)
        ok = np.isfinite(dist)
        matches = int(ok.sum())
        if matches < min_matches:
            return None
        p, q, n = moved[ok], data[idx[ok]], target_normals[idx[ok]]
        nx, ny = n[:, 0], n[:, 1]
        r = nx * (p[:, 0] - q[:, 0]) + ny * (p[:, 1] - q[:, 1])
        # d(moved)/d(dx, dy, dyaw) at the current motion: (1, 0), (0, 1), (-(py - cy), px - cx).
        jac = np.column_stack([nx, ny, -nx * (p[:, 1] - centre[1]) + ny * (p[:, 0] - centre[0])])
        w = kernel * kernel / (kernel + r * r) ** 2
        h = jac.T @ (jac * w[:, None])
        g = jac.T @ (w * r)
        # A little damping (1e-6 of the information's scale) keeps unconstrained directions at 0.
        h += np.eye(3) * (1e-6 * max(float(np.trace(h)), 1e-12))
        step = -np.linalg.solve(h, g)
        # Compose: the increment rotates about the centre too, after the current motion.
        d0 = rotate_about(np.array([[dx, dy]]) + centre, centre, float(step[2]))[0] - centre
        dx, dy, dyaw = float(d0[0] + step[0]), float(d0[1] + step[1]), dyaw + float(step[2])
        rms = float(np.sqrt(np.mean(r * r)))
        if math.hypot(step[0], step[1]) < 1e-4 and abs(step[2]) < 1e-5:
            break
    return Se2Estimate(dx, dy, dyaw, matches, rms)


class PointMap:
    """The registered points (world frame, m), one per cube of edge ``spacing`` (the first kept),
    as KISS-ICP's voxel hash map; vectorised inserts, no per-point Python loop."""

    _SHIFT = 1 << 20  # keys of +-2^20 cubes per axis: +-26 km at 2.5 cm

    def __init__(self, spacing: float) -> None:
        if not (math.isfinite(spacing) and spacing > 0):
            raise ValueError(f"point map spacing must be > 0 m, got {spacing}")
        self.spacing = float(spacing)
        self.reset()

    def reset(self) -> None:
        self.points = np.empty((0, 3))
        self.normals = np.empty((0, 3))  # unit surface normals of the points
        self._keys = np.empty(0, dtype=np.int64)  # sorted

    def __len__(self) -> int:
        return len(self.points)

    def keys_of(self, points: np.ndarray) -> np.ndarray:
        """(N,) int64 key of each point's cube."""
        k = np.floor(points / self.spacing).astype(np.int64) + self._SHIFT
        return (k[:, 0] << 42) | (k[:, 1] << 21) | k[:, 2]

    def insert(self, points: np.ndarray, normals: np.ndarray) -> None:
        """Add ``points`` (N, 3) with their unit ``normals`` (N, 3) whose cubes hold no point yet (one per new cube)."""
        pts = np.asarray(points, dtype=float).reshape(-1, 3)
        nrm = np.asarray(normals, dtype=float).reshape(-1, 3)
        if len(pts) == 0:
            return
        keys = self.keys_of(pts)
        keys, first = np.unique(keys, return_index=True)
        pos = np.searchsorted(self._keys, keys)
        present = np.zeros(len(keys), dtype=bool)
        if len(self._keys):
            present = (pos < len(self._keys)) & (self._keys[np.minimum(pos, len(self._keys) - 1)] == keys)
        keys, first = keys[~present], first[~present]
        if len(keys) == 0:
            return
        all_keys = np.concatenate([self._keys, keys])
        order = np.argsort(all_keys, kind="stable")
        self._keys = all_keys[order]
        self.points = np.concatenate([self.points, pts[first]])[order]
        self.normals = np.concatenate([self.normals, nrm[first]])[order]

    def near(self, centre_xy: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
        """The points (and their normals) within ``radius`` m of ``centre_xy`` (2,) in the plane."""
        rel = self.points[:, :2] - np.asarray(centre_xy, dtype=float)
        keep = np.einsum("ij,ij->i", rel, rel) <= radius * radius
        return self.points[keep], self.normals[keep]


def wrap_angle(angle: float) -> float:
    """``angle`` (rad) in [-pi, pi)."""
    return (angle + math.pi) % (2 * math.pi) - math.pi


# ------------------------------------------------------------------- the stage part
class Registration:
    """Keeps the pose correction of one lap (see the module docstring).

    ``resolution``: the map's cell (m), from which the dead bands and distances follow;
    ``ground_tolerance``: the ground filter's (m): points this far above the fitted floor and more
    are matched (the floor itself says nothing about x, y, yaw).
    """

    def __init__(self, config: RegistrationConfig, resolution: float, ground_tolerance: float) -> None:
        self.config = config
        self.resolution = float(resolution)
        self.ground_tolerance = float(ground_tolerance)
        c = config
        self.dead_band = c.dead_band_cells * self.resolution
        self.yaw_dead_band = self.dead_band / c.match_range
        self.max_distance = c.max_correspondence_cells * self.resolution
        self.points = PointMap(c.point_spacing_cells * self.resolution)
        self.reset()

    @property
    def enabled(self) -> bool:
        return self.config.method != "none"

    def reset(self) -> None:
        """Forget the correction, the point map and the distances travelled."""
        self.points.reset()
        self.correction = PoseCorrection()  # published: what the mapper and the controller use
        self._internal = np.zeros(4)  # dx, dy, dz, dyaw: the best estimate, updated every frame
        self._last_xy: np.ndarray | None = None  # odometry x, y at the last frame
        self._since_xy = 0.0  # m travelled (odometry) since the last accepted x, y, yaw correction
        self._since_floor = 0.0  # m travelled since the last accepted floor fit
        self.frames = 0
        self.rejected = 0  # frames whose correction the gate refused
        self.last_estimate: Se2Estimate | None = None
        self.last_floor: float | None = None  # m: the last frame's fitted floor (its own frame), None if none

    # ---------------------------------------------------------------- poses
    def corrected_pose(self, x: float, y: float, z: float, yaw: float) -> tuple[float, float, float, float]:
        """The odometry pose with the published correction added (unchanged, bit for bit, when it is zero)."""
        c = self.correction
        if c.is_zero:
            return x, y, z, yaw
        return x + c.dx, y + c.dy, z + c.dz, wrap_angle(yaw + c.dyaw)

    def corrected_body(self, position: np.ndarray, rotation: np.ndarray, internal: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """Trunk position (3,) and rotation (3, 3) with the published (or ``internal``) correction."""
        d = self._internal if internal else np.array([self.correction.dx, self.correction.dy, self.correction.dz, self.correction.dyaw])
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
        (:func:`image_normals`; NaN: none, not added to the point map); ``odom_position`` (3,):
        the odometry's trunk position, m."""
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

        floor = self._fit_floor(pts, centre)
        if floor is not None:
            self._internal[2] -= floor
            self._since_floor = 0.0
            pts = pts - np.array([0.0, 0.0, floor])

        source, source_normals = self._source(pts, np.asarray(normals, dtype=float), centre)
        self.last_estimate = None
        if len(self.points) and len(source) >= c.min_matches:
            local, local_normals = self.points.near(centre, c.match_range + self.max_distance)
            if len(local) >= c.min_matches:
                tree = cKDTree(local)
                est = icp_se2(source, tree, local_normals, centre, self.max_distance, c.iterations, c.min_matches)
                self.last_estimate = est
                if est is not None and self._passes_gate(est):
                    # The motion rotates about the trunk, so the trunk moves by (dx, dy) only.
                    self._internal[:2] += (est.dx, est.dy)
                    self._internal[3] = wrap_angle(self._internal[3] + est.dyaw)
                    source = apply_se2(source, centre, est.dx, est.dy, est.dyaw)
                    source_normals = source_normals.copy()
                    source_normals[:, :2] = rotate_about(source_normals[:, :2], np.zeros(2), est.dyaw)
                    self._since_xy = 0.0
                elif est is not None:
                    self.rejected += 1
        has_normal = np.all(np.isfinite(source_normals), axis=1)
        self.points.insert(source[has_normal], source_normals[has_normal])
        self._publish()
        return self.correction

    def _fit_floor(self, points: np.ndarray, centre_xy: np.ndarray) -> float | None:
        """The frame's floor height (m, about 0 when the internal z is right), searched from the
        drift possible since the last fit below, and up to below the lowest obstacle above (nothing
        lies below the floor; an obstacle's top is never taken for it)."""
        c = self.config
        drift = c.floor_dead_band + c.floor_bin + c.max_drift_rate * self._since_floor
        up = min(drift, LOWEST_OBSTACLE - c.floor_bin)
        # fit_floor_height's window is symmetric about its expected height: centre it between the bounds.
        mid = (up - drift) / 2.0
        floor = fit_floor_height(points, centre_xy, mid, (up + drift) / 2.0, c.floor_near_field, c.floor_bin, c.floor_min_points)
        self.last_floor = floor
        return floor

    def _source(self, points: np.ndarray, normals: np.ndarray, centre_xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The frame's points to match (and their normals): above the floor (the ground filter's
        tolerance), within the match range, one per point-map cube."""
        c = self.config
        rel = points[:, :2] - centre_xy
        keep = (np.einsum("ij,ij->i", rel, rel) <= c.match_range * c.match_range) & (points[:, 2] > self.ground_tolerance)
        source, source_normals = points[keep], normals[keep]
        if len(source):
            first = np.unique(self.points.keys_of(source), return_index=True)[1]
            source, source_normals = source[first], source_normals[first]
        return source, source_normals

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
