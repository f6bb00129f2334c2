"""3D occupancy voxel maps and their 2D projections (the original's ``octomap_server``).

Two backends behind one interface (:class:`VoxelMap`), built by :func:`make_voxel_map`:

- ``"octomap"`` (:class:`OctomapVoxelMap`): real OctoMap (``octomap-python``), the
  reference. Needs ``pip install "awesomedog-gym[octomap]"``.
- ``"numpy"`` (:class:`NumpyVoxelMap`): a dense, vectorised log-odds voxel grid over the
  map bounds; inserts 10-20x and insert + projections 30-100x faster than the OctoMap
  backend (whose 2D projection iterates the tree's leaves in Python), checked against
  OctoMap in ``tests/test_voxel_map.py`` and ``benchmarks/mapping.py``.

World frame: x east, y north, z up, metres. Voxel ``(i, j, k)`` is the cube
``[i res, (i+1) res) x [j res, (j+1) res) x [k res, (k+1) res)``, OctoMap's key lattice
(``key = floor(coord / res)``, with coordinates rounded to float32 as OctoMap stores them).

Sensor model (OctoMap / octomap_server, stack.md section 2): hit 0.7, miss 0.4, clamping
0.12 .. 0.97, occupied when the probability is >= 0.5; log-odds are float32 sums
exactly as OctoMap computes them (+0.8473 hit, -0.4055 miss, clamp [-1.9924, 3.4761],
occupied when L >= 0). A voxel never updated is unknown.

One scan (:meth:`VoxelMap.insert`), octomap_server's ``insertScan`` with its ground filter:

- every point (obstacle or clear-only) casts a ray from the sensor origin; every voxel
  the ray crosses gets one miss, the end voxel excluded (OctoMap's ``computeRayKeys``);
- the end voxel of each *obstacle* point (``points_world``) gets one hit; the end voxel
  of a *clear-only* point (``free_only_points``, e.g. the ground) gets nothing from its
  own ray;
- a voxel is updated at most once per scan and a hit wins over a miss;
- a point farther than ``max_range`` from the origin clears its ray up to ``max_range``
  (the truncated end voxel excluded, as ``OcTree::insertPointCloud``) and marks nothing.

2D projection (:meth:`VoxelMap.project`), octomap_server's ``update2DMap``: every leaf
whose z-interval ``[zc - s/2, zc + s/2]`` strictly overlaps ``(min_z, max_z)`` projects
onto every 2D cell of its footprint; occupied (100) overrides free (0); cells nothing
projects onto stay unknown (-1). The grid covers ``bounds`` (snapped outwards to the voxel
lattice), one cell per voxel column.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import TYPE_CHECKING, Union

import numpy as np

from awesomedog_gym.experts.occupancy_grid import FREE, OCCUPIED, UNKNOWN, OccupancyGrid

if TYPE_CHECKING:
    from awesomedog_gym.track import Bounds

#: ``Track.bounds`` (anything with x_min, x_max, y_min, y_max) or ``(x_min, y_min, x_max, y_max)``, m.
BoundsLike = Union["Bounds", "tuple[float, float, float, float]"]

#: Crossings per chunk of the vectorised DDA: small enough that a chunk's per-crossing arrays
#: (~7 x 4 bytes each) stay in a core's L2 cache, large enough that numpy's per-call cost is small.
_CAST_CHUNK = 16384

OCTOMAP_INSTALL_HINT = 'pip install "awesomedog-gym[octomap]"'


def _logodds(p: float) -> np.float32:
    """OctoMap's ``logodds``: ``(float) log(p / (1 - p))``."""
    return np.float32(math.log(p / (1.0 - p)))


@dataclass(frozen=True)
class SensorModel:
    """Occupancy update probabilities (octomap_server's defaults, set by the original)."""

    prob_hit: float = 0.7
    prob_miss: float = 0.4
    clamp_min: float = 0.12
    clamp_max: float = 0.97
    occupancy_threshold: float = 0.5

    def __post_init__(self) -> None:
        for name in ("prob_hit", "prob_miss", "clamp_min", "clamp_max", "occupancy_threshold"):
            v = getattr(self, name)
            if not (0.0 < v < 1.0):
                raise ValueError(f"SensorModel.{name} must lie in (0, 1), got {v}")
        if not (self.prob_miss < 0.5 < self.prob_hit):
            raise ValueError("SensorModel needs prob_miss < 0.5 < prob_hit")
        if not (self.clamp_min < self.occupancy_threshold < self.clamp_max):
            raise ValueError("SensorModel needs clamp_min < occupancy_threshold < clamp_max")

    @property
    def log_hit(self) -> np.float32:
        return _logodds(self.prob_hit)

    @property
    def log_miss(self) -> np.float32:
        return _logodds(self.prob_miss)

    @property
    def log_clamp_min(self) -> np.float32:
        return _logodds(self.clamp_min)

    @property
    def log_clamp_max(self) -> np.float32:
        return _logodds(self.clamp_max)

    @property
    def log_threshold(self) -> np.float32:
        return _logodds(self.occupancy_threshold)


@dataclass(frozen=True)
class MapVolume:
    """The mapped volume on the voxel lattice: keys ``[key_min, key_min + shape_xyz)``.

    ``key_min`` (3,) integer voxel keys of the lower corner; ``shape_xyz`` (nx, ny, nz).
    The 2D maps cover the x-y extent; ``z`` only limits the numpy grid.
    """

    resolution: float
    key_min: tuple[int, int, int]
    shape_xyz: tuple[int, int, int]

    @classmethod
    def from_bounds(cls, bounds: BoundsLike, resolution: float, z_range: tuple[float, float]) -> "MapVolume":
        """``bounds``: anything with ``x_min, x_max, y_min, y_max`` (m), e.g. ``Track.bounds``,
        or a 4-tuple ``(x_min, y_min, x_max, y_max)`` as ``OccupancyGrid.from_bounds``.
        The box is snapped outwards to the voxel lattice."""
        if not (np.isfinite(resolution) and resolution > 0):
            raise ValueError(f"resolution must be > 0, got {resolution}")
        if hasattr(bounds, "x_min"):
            x0, y0, x1, y1 = bounds.x_min, bounds.y_min, bounds.x_max, bounds.y_max
        else:
            try:
                x0, y0, x1, y1 = (float(v) for v in bounds)
            except (TypeError, ValueError):
                raise ValueError("bounds must have x_min/x_max/y_min/y_max or be (x_min, y_min, x_max, y_max)") from None
        z0, z1 = (float(v) for v in z_range)
        lo = np.array([x0, y0, z0], dtype=float)
        hi = np.array([x1, y1, z1], dtype=float)
        if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)) and np.all(lo < hi)):
            raise ValueError(f"map bounds need min < max on every axis, got x {x0}..{x1}, y {y0}..{y1}, z {z0}..{z1}")
        inv = 1.0 / resolution
        kmin = np.floor(lo * inv + 1e-9).astype(np.int64)
        kmax = np.ceil(hi * inv - 1e-9).astype(np.int64)
        return cls(float(resolution), tuple(int(k) for k in kmin), tuple(int(k) for k in kmax - kmin))

    @property
    def origin_xy(self) -> tuple[float, float]:
        return (self.key_min[0] * self.resolution, self.key_min[1] * self.resolution)

    @property
    def lower(self) -> np.ndarray:
        return np.array(self.key_min, dtype=float) * self.resolution

    @property
    def upper(self) -> np.ndarray:
        return (np.array(self.key_min, dtype=float) + np.array(self.shape_xyz)) * self.resolution

    def empty_grid(self) -> OccupancyGrid:
        return OccupancyGrid(self.resolution, self.shape_xyz[0], self.shape_xyz[1], self.origin_xy)


def _as_points(points: np.ndarray | None, name: str) -> np.ndarray:
    if points is None:
        return np.empty((0, 3))
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise ValueError(f"{name} must have shape (N, 3), got {pts.shape}")
    if not np.isfinite(pts.sum()):  # one pass; a finite sum means finite entries
        if np.all(np.isfinite(pts)):
            raise ValueError(f"{name} has absurdly large coordinates (metres expected)")
        raise ValueError(f"{name} has non-finite coordinates (NaN/inf); drop invalid depth pixels first")
    return pts


def _split_scan(points_world, free_only_points, free_only_mask) -> tuple[np.ndarray, np.ndarray]:
    """All points of a scan (N, 3) and the mask (N,) of the clear-only ones."""
    hits_p = _as_points(points_world, "points_world")
    if free_only_mask is not None:
        if free_only_points is not None:
            raise ValueError("pass either free_only_points or free_only_mask, not both")
        mask = np.asarray(free_only_mask, dtype=bool)
        if mask.shape != (len(hits_p),):
            raise ValueError(f"free_only_mask must have shape ({len(hits_p)},), got {mask.shape}")
        return hits_p, mask
    free_p = _as_points(free_only_points, "free_only_points")
    if len(free_p) == 0:
        return hits_p, np.zeros(len(hits_p), dtype=bool)
    mask = np.zeros(len(hits_p) + len(free_p), dtype=bool)
    mask[len(hits_p) :] = True
    return np.concatenate([hits_p, free_p]), mask


def _as_origin(origin: np.ndarray) -> np.ndarray:
    o = np.asarray(origin, dtype=float)
    if o.shape != (3,):
        raise ValueError(f"sensor_origin must have shape (3,), got {o.shape}")
    if not np.all(np.isfinite(o)):
        raise ValueError(f"sensor_origin must be finite, got {o.tolist()}")
    return o


def _column_min_max(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-column min and max of an (N, 3) array (column by column: ~10x faster than axis=0)."""
    return (np.array([a[:, k].min() for k in range(a.shape[1])]), np.array([a[:, k].max() for k in range(a.shape[1])]))


def _band_overlaps(zc: np.ndarray, size: np.ndarray | float, min_z: float, max_z: float) -> np.ndarray:
    """octomap_server's test: ``z + s/2 > min_z and z - s/2 < max_z``."""
    half = np.asarray(size) / 2.0
    return (zc + half > min_z) & (zc - half < max_z)


class VoxelMap(ABC):
    """A 3D occupancy map fed by depth scans and projected to 2D occupancy grids.

    ``resolution`` (m), ``max_range`` (m) and ``volume`` (:class:`MapVolume`) are fixed at
    construction.
    """

    backend: str = ""

    def __init__(
        self,
        bounds: BoundsLike,
        resolution: float = 0.05,
        max_range: float = 15.0,
        z_range: tuple[float, float] = (-0.1, 1.0),
        sensor: SensorModel = SensorModel(),
    ) -> None:
        if not (np.isfinite(max_range) and max_range > 0):
            raise ValueError(f"max_range must be > 0, got {max_range}")
        self.volume = MapVolume.from_bounds(bounds, resolution, z_range)
        self.resolution = float(resolution)
        self.max_range = float(max_range)
        self.sensor = sensor
        self.scans = 0

    @abstractmethod
    def insert(
        self,
        points_world: np.ndarray,
        sensor_origin: np.ndarray,
        free_only_points: np.ndarray | None = None,
        *,
        free_only_mask: np.ndarray | None = None,
    ) -> None:
        """Integrate one scan.

        ``points_world`` (N, 3): obstacle returns, world frame, m (ray clears, end voxel hit).
        ``sensor_origin`` (3,): world position of the sensor, m.
        ``free_only_points`` (M, 3): returns whose rays only clear free space (the ground).
        ``free_only_mask`` (N,) bool: alternatively, which of ``points_world`` are such
        clear-only returns (saves splitting the cloud).
        Points outside the map volume are not marked occupied; their rays still clear
        the voxels they cross inside it. Non-finite input raises ``ValueError``.
        """

    @abstractmethod
    def project(self, min_z: float, max_z: float) -> OccupancyGrid:
        """The 2D map of the band ``(min_z, max_z)`` (m) over the map bounds (100 / 0 / -1)."""

    @abstractmethod
    def occupancy_at(self, points_world: np.ndarray) -> np.ndarray:
        """int8 per point: ``OCCUPIED`` (100), ``FREE`` (0) or ``UNKNOWN`` (-1) of its voxel."""

    @abstractmethod
    def reset(self) -> None:
        """Forget everything (all voxels unknown)."""

    @abstractmethod
    def occupied_voxels(self) -> tuple[np.ndarray, np.ndarray]:
        """Centres (N, 3) and edge lengths (N,) of the occupied voxels (OctoMap: leaves), world frame, m."""

    def _check_band(self, min_z: float, max_z: float) -> tuple[float, float]:
        min_z, max_z = float(min_z), float(max_z)
        if not (math.isfinite(min_z) and math.isfinite(max_z) and min_z < max_z):
            raise ValueError(f"projection band needs finite min_z < max_z, got {min_z}, {max_z}")
        return min_z, max_z


# =============================================================================== numpy
class NumpyVoxelMap(VoxelMap):
    """Dense log-odds voxel grid over ``volume``, vectorised over all rays of a scan.

    Storage: float32 log-odds (NaN = unknown) and an int8 state (-1 unknown, 0 free,
    1 occupied), (nz, ny, nx) C-order with a one-voxel margin on every side (never
    projected: it absorbs rounding at the faces), so a projection is a max over z-slices.

    Ray casting is exact 3D DDA, vectorised: the voxels a segment crosses are its start
    voxel plus, for each boundary plane it crosses (``|dkey|`` per axis), the voxel it
    enters there, all computed at once from the crossing parameters with no per-ray loop.
    Per-crossing arithmetic is float32 (positions to ~1e-5 voxel), the rest float64 on
    OctoMap's float32-rounded coordinates; with ``dedupe_rays=False`` the voxel map equals
    OctoMap's voxel for voxel, log-odds included, but for rays passing within rounding of
    a voxel edge (``tests/test_voxel_map.py``). Memory: ~15 bytes per voxel (the course at
    5 cm: 1.06 M voxels, 16 MB).

    ``dedupe_rays`` (default on): one ray per distinct end voxel (the first point of the
    scan in it), like OctoMap's ``discretize`` option but towards a real point. Rays from
    one origin into one end voxel cross nearly the same voxels; the projected maps differ
    from OctoMap's one-ray-per-point on well under 1 % of known cells and ~2 % of occupied
    ones (measured in the tests and in ``benchmarks/mapping.py``), for a scan up to 5x
    cheaper (320x240 frames).

    Rays are clipped to the volume; voxels outside it are never updated.
    """

    backend = "numpy"

    def __init__(
        self,
        bounds: BoundsLike,
        resolution: float = 0.05,
        max_range: float = 15.0,
        z_range: tuple[float, float] = (-0.1, 1.0),
        sensor: SensorModel = SensorModel(),
        dedupe_rays: bool = True,
    ) -> None:
        super().__init__(bounds, resolution, max_range, z_range, sensor)
        self.dedupe_rays = bool(dedupe_rays)
        nx, ny, nz = self.volume.shape_xyz
        self._dims_f = np.array([nx, ny, nz], dtype=np.float64)
        # Storage with a one-voxel margin: storage key = key - (key_min - 1).
        px, py, pz = nx + 2, ny + 2, nz + 2
        self._pshape = (pz, py, px)
        self._strides_f = np.array([1, px, px * py], dtype=np.float64)
        self._kpad_f = np.array(self.volume.key_min, dtype=np.float64) - 1.0
        self._key_first = np.array(self.volume.key_min, dtype=np.float64)  # keys of the volume, inclusive
        self._key_last = self._key_first + self._dims_f - 1.0
        self._lin_offset = float(self._kpad_f @ self._strides_f)  # storage index = key @ strides - this
        self._n = px * py * pz
        self._inv = 1.0 / self.resolution
        self._lo = self.volume.lower
        self._hi = self.volume.upper
        self._hit = sensor.log_hit
        self._miss = sensor.log_miss
        self._cmin = sensor.log_clamp_min
        self._cmax = sensor.log_clamp_max
        self._thres = sensor.log_threshold
        self._touched = np.zeros(self._n, dtype=bool)
        self._hitmark = np.zeros(self._n, dtype=bool)
        self._owner = np.full(self._n, -1, dtype=np.int32)
        self._arange = np.arange(1 << 16, dtype=np.float32)
        self.reset()

    # ----------------------------------------------------------------- state
    def reset(self) -> None:
        self.logodds = np.full(self._n, np.nan, dtype=np.float32)
        self.state = np.full(self._n, -1, dtype=np.int8)
        self.scans = 0

    @property
    def state_grid(self) -> np.ndarray:
        """(nz, ny, nx) int8 view of the volume: -1 unknown, 0 free, 1 occupied."""
        return self.state.reshape(self._pshape)[1:-1, 1:-1, 1:-1]

    @property
    def logodds_grid(self) -> np.ndarray:
        """(nz, ny, nx) float32 view of the log-odds (NaN = unknown)."""
        return self.logodds.reshape(self._pshape)[1:-1, 1:-1, 1:-1]

    def occupied_voxels(self) -> tuple[np.ndarray, np.ndarray]:
        flat = np.flatnonzero(self.state == 1)  # the margin is never updated: all inside the volume
        kz, ky, kx = np.unravel_index(flat, self._pshape)
        keys = np.column_stack([kx, ky, kz]) + (np.asarray(self.volume.key_min) - 1)
        return (keys + 0.5) * self.resolution, np.full(len(keys), self.resolution)

    def _storage_keys(self, points: np.ndarray) -> np.ndarray:
        """OctoMap's ``coordToKey`` (floor(float32(coord) / res)) relative to the storage, float64."""
        kf = np.floor(points.astype(np.float32).astype(np.float64) * self._inv)
        kf -= self._kpad_f
        return kf

    def _inside_keys(self, kf: np.ndarray) -> np.ndarray:
        """Which of the (N, 3) OctoMap keys lie in the volume (column by column)."""
        ok = (kf[:, 0] >= self._key_first[0]) & (kf[:, 0] <= self._key_last[0])
        for c in (1, 2):
            ok &= kf[:, c] >= self._key_first[c]
            ok &= kf[:, c] <= self._key_last[c]
        return ok

    def _inside(self, kf: np.ndarray) -> np.ndarray:
        ok = (kf >= 1.0) & (kf <= self._dims_f)
        return ok[:, 0] & ok[:, 1] & ok[:, 2]

    def occupancy_at(self, points_world: np.ndarray) -> np.ndarray:
        pts = _as_points(points_world, "points_world")
        kf = self._storage_keys(pts)
        inside = self._inside(kf)
        out = np.full(len(pts), UNKNOWN, dtype=np.int8)
        s = self.state[(kf[inside] @ self._strides_f).astype(np.intp)]
        out[inside] = np.where(s == 1, OCCUPIED, np.where(s == 0, FREE, UNKNOWN))
        return out

    # ---------------------------------------------------------------- insert
    def insert(
        self,
        points_world: np.ndarray,
        sensor_origin: np.ndarray,
        free_only_points: np.ndarray | None = None,
        *,
        free_only_mask: np.ndarray | None = None,
    ) -> None:
        o = _as_origin(sensor_origin)
        pts, clear_only = _split_scan(points_world, free_only_points, free_only_mask)
        self.scans += 1
        if len(pts) == 0:
            return
        # OctoMap stores coordinates as float32: round the same way so both see the same voxels.
        o = o.astype(np.float32).astype(np.float64)
        ends = pts.astype(np.float32).astype(np.float64)
        can_hit = ~clear_only

        # Max range: truncate, mark nothing (the end voxel of the truncated ray is excluded too).
        lo_pt, hi_pt = _column_min_max(ends)
        if np.linalg.norm(np.maximum(np.abs(lo_pt - o), np.abs(hi_pt - o))) > self.max_range:
            d = ends - o
            d2 = np.einsum("ij,ij->i", d, d)
            far = d2 > self.max_range**2
            if np.any(far):
                ends[far] = (o + d[far] * (self.max_range / np.sqrt(d2[far]))[:, None]).astype(np.float32)
                can_hit &= ~far

        # Voxel keys (float64: exact for these integers, and fast), tested column by column against
        # the volume's key range (an (N, 3) op with a (3,) operand runs a 3-long inner loop per row).
        kf = np.floor(ends * self._inv)
        k_lo, k_hi = _column_min_max(kf)
        if np.all(k_lo >= self._key_first) and np.all(k_hi <= self._key_last):
            in_idx = np.arange(len(kf))
            out_idx = in_idx[:0]
        else:
            inside = self._inside_keys(kf)
            in_idx = np.flatnonzero(inside)
            out_idx = np.flatnonzero(~inside)
        lin = (kf @ self._strides_f - self._lin_offset).astype(np.intp)  # storage index, valid where inside
        hit_lin = lin[in_idx[can_hit[in_idx]]]

        # Rays: one per distinct in-volume end voxel (or one per point), plus rays clipped to the volume.
        if self.dedupe_rays and len(in_idx):
            lin_in = lin[in_idx]
            owner = self._owner
            order = np.arange(len(in_idx))
            owner[lin_in[::-1]] = order[::-1]  # the first point of each voxel wins
            rep = in_idx[owner[lin_in] == order]
            owner[lin_in] = -1
        else:
            rep = in_idx
        if np.all((o >= self._lo) & (o < self._hi)):
            seg_end = ends[rep]
            include_end = np.zeros(len(rep), dtype=bool)
            if len(out_idx):
                # Clip to the volume (slab method); a clipped end lies just inside the last voxel
                # the ray crosses in the volume, which is then free (the ray goes on).
                _, s1, t1, okc = self._clip(o, ends[out_idx])
                seg_end = np.concatenate([seg_end, s1[okc]])
                include_end = np.concatenate([include_end, (t1 < 1.0)[okc]])
            seg_start = np.broadcast_to(o, seg_end.shape)
        else:  # sensor outside the volume: clip every ray at both ends
            s0, s1, t1, okc = self._clip(o, ends[np.concatenate([rep, out_idx])])
            seg_start, seg_end, include_end = s0[okc], s1[okc], (t1 < 1.0)[okc]
        free_lin = self._cast(seg_start, seg_end, include_end)

        # One update per touched voxel, hits over misses.
        touched, hitmark = self._touched, self._hitmark
        touched[free_lin] = True
        touched[hit_lin] = True
        hitmark[hit_lin] = True
        idx = np.flatnonzero(touched)
        is_hit = hitmark[idx]
        touched[idx] = False
        hitmark[idx] = False
        L = self.logodds[idx]
        L[np.isnan(L)] = 0.0  # unknown: log-odds 0
        L += np.where(is_hit, self._hit, self._miss)
        np.clip(L, self._cmin, self._cmax, out=L)
        self.logodds[idx] = L
        self.state[idx] = L >= self._thres

    def _clip(self, o: np.ndarray, ends: np.ndarray):
        """Clip segments o -> ends to the volume box, shrunk by a hair. Returns start, end, t1, ok."""
        eps = 1e-6 * self.resolution
        lo, hi = self._lo + eps, self._hi - eps
        d = ends - o
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = 1.0 / d
            ta = (lo - o) * inv
            tb = (hi - o) * inv
        inside_o = (o >= lo) & (o <= hi)
        tmin = np.where(d == 0, np.where(inside_o, -np.inf, np.inf), np.minimum(ta, tb))
        tmax = np.where(d == 0, np.where(inside_o, np.inf, -np.inf), np.maximum(ta, tb))
        t0 = np.maximum(np.maximum(np.maximum(tmin[:, 0], tmin[:, 1]), tmin[:, 2]), 0.0)
        t1 = np.minimum(np.minimum(np.minimum(tmax[:, 0], tmax[:, 1]), tmax[:, 2]), 1.0)
        ok = t0 < t1
        return o + t0[:, None] * d, o + t1[:, None] * d, t1, ok

    def _cast(self, starts: np.ndarray, ends: np.ndarray, include_end: np.ndarray) -> np.ndarray:
        """Storage indices of the voxels crossed by segments starts -> ends (3D DDA, vectorised).

        A segment crosses its start voxel, then one new voxel per boundary plane it crosses:
        at the j-th plane along axis a the voxel index along a is ``ks + s (j + 1)`` and the
        other two are the floor of the position there, so all crossings of all segments
        are computed at once, in any order. The end voxel (entered at the last crossing) is
        excluded unless ``include_end``; a segment inside one voxel gives nothing unless
        ``include_end`` (OctoMap's ``computeRayKeys``). Excluded entries point at the
        margin voxel 0; duplicates are not removed.
        """
        if len(ends) == 0:
            return np.empty(0, dtype=np.int32)
        inv = self._inv
        s_vox = starts * inv  # positions in voxel units
        e_vox = ends * inv
        ks = np.floor(s_vox)
        dk = np.floor(e_vox) - ks
        nsteps = np.abs(dk).astype(np.intp)
        moving = (nsteps[:, 0] + nsteps[:, 1] + nsteps[:, 2]) > 0
        scaled = e_vox - s_vox  # voxel units per unit of the segment parameter t
        ks_rel = ks - self._kpad_f
        strides = self._strides_f
        kpad = self._kpad_f
        first_vox = (ks_rel[moving | include_end] @ strides).astype(np.int32)
        n_axis = [int(nsteps[:, a].sum()) for a in range(3)]
        out = np.empty(len(first_vox) + sum(n_axis), dtype=np.int32)  # < 2^31 voxels: 4 bytes do
        out[: len(first_vox)] = first_vox
        offset = len(first_vox)
        if len(self._arange) < max(n_axis):
            self._arange = np.arange(1 << int(max(n_axis) - 1).bit_length(), dtype=np.float32)
        t_last = np.full((len(ends), 3), -np.inf)
        per_axis = []
        with np.errstate(divide="ignore", invalid="ignore"):
            for a in range(3):
                sel = np.flatnonzero(nsteps[:, a])
                if len(sel) == 0:
                    per_axis.append(None)
                    continue
                n_s = nsteps[sel, a]
                s = np.sign(dk[sel, a])
                dt = 1.0 / np.abs(scaled[sel, a])
                # First boundary crossed along a: plane ks + (s > 0), in voxel units.
                t0 = (ks[sel, a] + (s > 0) - s_vox[sel, a]) / scaled[sel, a]
                t_last[sel, a] = t0 + (n_s - 1) * dt
                per_axis.append((sel, n_s, s, t0, dt))
        last = np.maximum(np.maximum(t_last[:, 0], t_last[:, 1]), t_last[:, 2])
        drop_last = moving & ~include_end
        s_cols = [np.ascontiguousarray(s_vox[:, c]) for c in range(3)]
        v_cols = [np.ascontiguousarray(scaled[:, c]) for c in range(3)]
        for a in range(3):
            item = per_axis[a]
            if item is None:
                continue
            sel, n_s, s, t0, dt = item
            c1, c2 = [c for c in range(3) if c != a]
            # Per segment: the entered index along a is ks + s (j + 1), i.e. linear part base + j step;
            # along c the position at crossing j is p_c + j q_c, its voxel the floor of that.
            per_seg = np.empty((7, len(sel)), dtype=np.float32)
            per_seg[1] = (ks_rel[sel, a] + s) * strides[a]
            per_seg[2] = s * strides[a]
            per_seg[3] = dt * v_cols[c1][sel]
            per_seg[4] = s_cols[c1][sel] + t0 * v_cols[c1][sel] - kpad[c1]
            per_seg[5] = dt * v_cols[c2][sel]
            per_seg[6] = s_cols[c2][sel] + t0 * v_cols[c2][sel] - kpad[c2]
            # The last crossing of a segment enters its end voxel: drop it unless include_end.
            drop = drop_last[sel] & (t_last[sel, a] == last[sel])
            # Chunks of ~CHUNK crossings, so the per-crossing arrays stay in cache.
            ends_cum = np.cumsum(n_s)
            cuts = np.searchsorted(ends_cum, np.arange(_CAST_CHUNK, int(ends_cum[-1]), _CAST_CHUNK), side="right")
            for i0, i1 in zip(np.concatenate([[0], cuts]), np.concatenate([cuts, [len(sel)]])):
                if i1 <= i0:
                    continue
                offset = self._cast_chunk(out, offset, per_seg[:, i0:i1], n_s[i0:i1], drop[i0:i1], strides[c1], strides[c2])
        return out

    def _cast_chunk(self, out, offset, per_seg, n_s, drop, stride1, stride2) -> int:
        """The crossings of some segments along one axis into ``out[offset:]``; the new offset."""
        total = int(n_s.sum())
        first = np.cumsum(n_s) - n_s
        per_seg[0] = first
        # One 2D repeat is several times faster than seven 1D ones. Per-crossing arithmetic in
        # float32: exact for these integers (< 2^24), positions to ~1e-5 voxel.
        rep = np.repeat(per_seg, n_s, axis=1)
        jf = self._arange[:total] - rep[0]
        lin = rep[2] * jf
        lin += rep[1]
        tmp = rep[3]
        tmp *= jf
        tmp += rep[4]
        np.floor(tmp, out=tmp)
        tmp *= np.float32(stride1)
        lin += tmp
        tmp = rep[5]
        tmp *= jf
        tmp += rep[6]
        np.floor(tmp, out=tmp)
        tmp *= np.float32(stride2)
        lin += tmp
        lin[(first + n_s - 1)[drop]] = 0.0
        out[offset : offset + total] = lin
        return offset + total

    # --------------------------------------------------------------- project
    def project(self, min_z: float, max_z: float) -> OccupancyGrid:
        min_z, max_z = self._check_band(min_z, max_z)
        nz = self.volume.shape_xyz[2]
        kz = np.arange(nz) + self.volume.key_min[2]
        # OctoMap's keyToCoord: (key + 0.5) * res.
        zc = (kz.astype(np.float64) + 0.5) * self.resolution
        band = np.flatnonzero(_band_overlaps(zc, self.resolution, min_z, max_z))
        grid = self.volume.empty_grid()
        if len(band):
            s = self.state.reshape(self._pshape)[band[0] + 1 : band[-1] + 2, 1:-1, 1:-1].max(axis=0)
            lut = np.array([UNKNOWN, FREE, OCCUPIED], dtype=np.int8)
            grid.data[:] = lut[s.reshape(-1).astype(np.intp) + 1]
        return grid


# ============================================================================= octomap
def _import_octomap():
    try:
        import octomap  # noqa: PLC0415
    except ImportError as exc:
        raise ImportError(
            f"the 'octomap' voxel-map backend needs OctoMap's Python bindings (module 'octomap'): "
            f"{OCTOMAP_INSTALL_HINT}  (or use backend='numpy')"
        ) from exc
    return octomap


class OctomapVoxelMap(VoxelMap):
    """Real OctoMap (``octomap.OcTree``), the reference backend.

    Obstacle points go through ``OcTree.insertPointCloud`` (one ray per point, each voxel
    updated once per scan, hits over misses), exactly octomap_server's update.

    Clear-only points (octomap_server inserts ground points "only as free": misses on the
    ray, end voxel excluded, nothing on the end voxel) cannot be passed to
    ``insertPointCloud`` as such, and the bindings do not expose ``computeRayKeys``. They
    are made exact like this: each clear-only point ``p`` is replaced by ``p'``, moved back
    along its ray to 20 um before the ray enters ``p``'s voxel, so ``p'`` lies in ``q``, the
    last voxel the ray crosses before ``p``'s voxel. ``insertPointCloud`` then clears the
    same voxels as the ray to ``p`` except ``q``, and hits ``q``. Afterwards each such ``q``
    that is not an obstacle end voxel of this scan gets the value a miss would have given
    it (read before the insertion, set with ``setLogOdds``): every ``q`` *is* crossed by
    the ray to ``p``, so a miss is what octomap_server gives it. The result equals
    octomap_server's up to rays that pass within 20 um of a voxel corner. Clear-only
    points beyond ``max_range`` are inserted unchanged (OctoMap already treats them as
    clear-only). Obstacle points outside the map volume are handled as clear-only, like
    the numpy backend.
    """

    backend = "octomap"

    def __init__(
        self,
        bounds: BoundsLike,
        resolution: float = 0.05,
        max_range: float = 15.0,
        z_range: tuple[float, float] = (-0.1, 1.0),
        sensor: SensorModel = SensorModel(),
    ) -> None:
        self._octomap = _import_octomap()
        super().__init__(bounds, resolution, max_range, z_range, sensor)
        self._lo = self.volume.lower
        self._hi = self.volume.upper
        self._leaves: tuple[np.ndarray, ...] | None = None
        self.reset()

    def reset(self) -> None:
        tree = self._octomap.OcTree(self.resolution)
        s = self.sensor
        tree.setProbHit(s.prob_hit)
        tree.setProbMiss(s.prob_miss)
        tree.setClampingThresMin(s.clamp_min)
        tree.setClampingThresMax(s.clamp_max)
        tree.setOccupancyThres(s.occupancy_threshold)
        self.tree = tree
        self._leaves = None
        self.scans = 0

    def _keys(self, points: np.ndarray) -> np.ndarray:
        inv = 1.0 / self.resolution
        return np.floor(points.astype(np.float32).astype(np.float64) * inv).astype(np.int64)

    def _centres(self, keys: np.ndarray) -> np.ndarray:
        return (keys.astype(np.float64) + 0.5) * self.resolution

    def _logodds_of(self, coord: np.ndarray) -> float | None:
        node = self.tree.search(coord)
        try:
            return node.getLogOdds()
        except self._octomap.NullPointerException:
            return None

    def occupancy_at(self, points_world: np.ndarray) -> np.ndarray:
        pts = _as_points(points_world, "points_world")
        out = np.full(len(pts), UNKNOWN, dtype=np.int8)
        thres = float(self.sensor.log_threshold)
        for i, c in enumerate(self._centres(self._keys(pts))):
            v = self._logodds_of(c)
            if v is not None:
                out[i] = OCCUPIED if v >= thres else FREE
        return out

    def insert(
        self,
        points_world: np.ndarray,
        sensor_origin: np.ndarray,
        free_only_points: np.ndarray | None = None,
        *,
        free_only_mask: np.ndarray | None = None,
    ) -> None:
        o = _as_origin(sensor_origin)
        pts, clear_only = _split_scan(points_world, free_only_points, free_only_mask)
        hits_p, free_p = pts[~clear_only], pts[clear_only]
        self.scans += 1
        self._leaves = None
        # Obstacle points outside the volume are clear-only (as in the numpy backend).
        keys_h = self._keys(hits_p)
        kmin = np.array(self.volume.key_min)
        kmax = kmin + np.array(self.volume.shape_xyz)
        inside = np.all((keys_h >= kmin) & (keys_h < kmax), axis=1)
        free_p = np.concatenate([free_p, hits_p[~inside]])
        hits_p = hits_p[inside]
        if len(hits_p) + len(free_p) == 0:
            return
        d = free_p - o
        dist = np.linalg.norm(d, axis=1)
        in_range = dist <= self.max_range
        shortened, q_keys = self._shorten(o, free_p[in_range])
        cloud = np.concatenate([hits_p, free_p[~in_range], shortened])
        if len(q_keys) == 0:
            self.tree.insertPointCloud(np.ascontiguousarray(cloud, dtype=np.float64), o, maxrange=self.max_range)
            return
        # q voxels to fix: not an obstacle end voxel of this scan.
        d_h = hits_p - o
        hit_keys = keys_h[inside][np.einsum("ij,ij->i", d_h, d_h) <= self.max_range**2]
        q_keys = np.unique(q_keys, axis=0)
        if len(hit_keys):
            hk = set(map(tuple, np.unique(hit_keys, axis=0).tolist()))
            q_keys = np.array([k for k in q_keys.tolist() if tuple(k) not in hk], dtype=np.int64).reshape(-1, 3)
        q_coords = self._centres(q_keys)
        prev = [self._logodds_of(c) for c in q_coords]
        self.tree.insertPointCloud(np.ascontiguousarray(cloud, dtype=np.float64), o, maxrange=self.max_range)
        miss, cmin, cmax = self.sensor.log_miss, self.sensor.log_clamp_min, self.sensor.log_clamp_max
        for c, lp in zip(q_coords, prev):
            value = np.float32(0.0 if lp is None else lp) + miss
            value = min(max(value, cmin), cmax)
            # The hit may have been skipped (node at the upper clamp, possibly a pruned leaf): a
            # small negative update (never skipped: after a hit the node is above the lower
            # clamp) expands the node down to the voxel; lazy, so nothing is pruned under us.
            node = self.tree.updateNode(c, float(-1e-3), True)
            node.setLogOdds(float(value))
        self.tree.updateInnerOccupancy()

    def _shorten(self, o: np.ndarray, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Clear-only points moved to just before the ray enters their voxel, and the keys of
        the voxels they land in. Points whose voxel is the origin's are dropped (no ray)."""
        if len(pts) == 0:
            return np.empty((0, 3)), np.empty((0, 3), dtype=np.int64)
        res = self.resolution
        kp = self._keys(pts)
        ko = self._keys(o[None])[0]
        d = pts - o
        with np.errstate(divide="ignore", invalid="ignore"):
            # Entry of the ray into p's voxel along each axis: the voxel face facing the origin.
            face = (kp + (d < 0)) * res
            t_axis = np.where(kp != ko, (face - o) / d, -np.inf)
        t_entry = t_axis.max(axis=1)
        moving = np.isfinite(t_entry)
        length = np.linalg.norm(d, axis=1)
        t = np.maximum(t_entry - 2e-5 / np.maximum(length, 1e-12), 0.0)
        short = o + t[:, None] * d
        short, d = short[moving], d[moving]
        keys = self._keys(short)
        return short, keys

    def occupied_voxels(self) -> tuple[np.ndarray, np.ndarray]:
        x, y, z, size, occ = self._leaf_arrays()
        return np.column_stack([x[occ], y[occ], z[occ]]), size[occ]

    # --------------------------------------------------------------- project
    def _leaf_arrays(self) -> tuple[np.ndarray, ...]:
        """(x, y, z, size, occupied) of all leaves (cached until the next insert)."""
        if self._leaves is None:
            tree = self.tree
            rows = [(it.getX(), it.getY(), it.getZ(), it.getSize(), tree.isNodeOccupied(it)) for it in tree.begin_leafs()]
            a = np.array(rows, dtype=np.float64).reshape(-1, 5)
            self._leaves = (a[:, 0], a[:, 1], a[:, 2], a[:, 3], a[:, 4] > 0.5)
        return self._leaves

    def project(self, min_z: float, max_z: float) -> OccupancyGrid:
        min_z, max_z = self._check_band(min_z, max_z)
        x, y, z, size, occ = self._leaf_arrays()
        grid = self.volume.empty_grid()
        sel = _band_overlaps(z, size, min_z, max_z)
        if not np.any(sel):
            return grid
        res = self.resolution
        nx, ny = grid.width, grid.height
        kx0, ky0 = self.volume.key_min[0], self.volume.key_min[1]
        flat = grid.data
        occupied_cells, free_cells = [], []
        x, y, size, occ = x[sel], y[sel], size[sel], occ[sel]
        n_side = np.maximum(np.rint(size / res).astype(np.int64), 1)
        # Lower-left key of each leaf's footprint (leaf corners lie on the lattice).
        cx = np.rint((x - size / 2) / res).astype(np.int64) - kx0
        cy = np.rint((y - size / 2) / res).astype(np.int64) - ky0
        for n in np.unique(n_side):  # a handful of leaf sizes, not a loop over leaves
            m = n_side == n
            offs = np.arange(n)
            gx = (cx[m][:, None, None] + offs[None, :, None]).repeat(n, axis=2)
            gy = (cy[m][:, None, None] + offs[None, None, :]).repeat(n, axis=1)
            ok = (gx >= 0) & (gx < nx) & (gy >= 0) & (gy < ny)
            cells = gy * nx + gx
            o_m = np.broadcast_to(occ[m][:, None, None], cells.shape)
            occupied_cells.append(cells[ok & o_m])
            free_cells.append(cells[ok & ~o_m])
        flat[np.concatenate(free_cells)] = FREE
        flat[np.concatenate(occupied_cells)] = OCCUPIED
        return grid


# ============================================================================= factory
BACKENDS = ("numpy", "octomap")


def make_voxel_map(
    backend: str = "numpy",
    bounds: BoundsLike | None = None,
    resolution: float = 0.05,
    max_range: float = 15.0,
    z_range: tuple[float, float] = (-0.1, 1.0),
    sensor: SensorModel = SensorModel(),
    **kwargs,
) -> VoxelMap:
    """A voxel map of the given backend (``"numpy"`` or ``"octomap"``).

    ``bounds``: x-y extent of the map (``Track.bounds`` or ``(x_min, y_min, x_max, y_max)``,
    m; default: the ``course`` track's bounds); ``resolution``: voxel edge (m);
    ``max_range``: rays are cut there (m); ``z_range``: (z_min, z_max) of the numpy grid
    (m; points outside it are not marked, their rays clear the part inside).
    Extra keyword arguments go to the backend (numpy: ``dedupe_rays``).
    """
    if bounds is None:
        from awesomedog_gym.track import Track

        bounds = Track.load("course").bounds
    if backend == "numpy":
        return NumpyVoxelMap(bounds, resolution, max_range, z_range, sensor, **kwargs)
    if backend == "octomap":
        return OctomapVoxelMap(bounds, resolution, max_range, z_range, sensor, **kwargs)
    raise ValueError(f"unknown voxel-map backend {backend!r}; choose one of {', '.join(BACKENDS)}")
