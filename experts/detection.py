"""Step / slope detection: the original's map-2 rule and a height-profile classifier.

World frame: x east, y north, z up, metres. Paths are (N, 2) world points from
the robot towards the goal (as :func:`~awesomedog_gym.experts.planner.plan_path`
returns them, about one map resolution apart).

* :func:`original_obstacle_ahead` - the original's rule (report 1.2, stack.md 5): read
  map 2 (ground filtered, z 0..5 m) at the first ``n_points`` path points with
  the original's index arithmetic; "obstacle ahead" when at least ``min_occupied``
  (more than 5 of 10) are occupied. It cannot tell a step from a slope.
* :func:`height_profile` + :func:`classify_obstacle` - the improvement: the
  maximum surface height along the path from the depth camera's points, and a
  rule that tells a step (one sharp rise to a plateau), a stair (two sharp
  rises) and a slope (a gradual rise of about 5..15 deg) from flat ground.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

import numpy as np

from awesomedog_gym.experts.occupancy_grid import OCCUPIED, OccupancyGrid
from awesomedog_gym.renamed import warn_renamed


class ObstacleKind(Enum):
    """What lies ahead on the path."""

    NONE = 0
    STEP = 1
    SLOPE = 2
    STAIR = 3


#: The original's detection window: the first 10 path points, "obstacle ahead" at 6 or more occupied (report 1.2).
ORIGINAL_WINDOW_POINTS = 10
ORIGINAL_MIN_OCCUPIED = 6


def original_obstacle_ahead(
    map2: OccupancyGrid,
    path: np.ndarray | None,
    n_points: int = ORIGINAL_WINDOW_POINTS,
    min_occupied: int = ORIGINAL_MIN_OCCUPIED,
) -> bool:
    """The original's rule: at least ``min_occupied`` of the first ``n_points`` path points lie on occupied map-2 cells.

    Cells by the original's formulas (``OccupancyGrid.index``: col = (x - origin_x) /
    res, row = (y - origin_y) / res, index = row * width + col); points off the
    map read unknown (not occupied). Fewer than ``min_occupied`` path points: False.
    """
    if path is None or len(path) == 0:
        return False
    pts = np.asarray(path, dtype=float)[:n_points]
    values = np.atleast_1d(map2.value_at(pts[:, 0], pts[:, 1]))
    return int(np.count_nonzero(values == OCCUPIED)) >= min_occupied


def occupied_count(map2: OccupancyGrid, path: np.ndarray | None, n_points: int = 10) -> int:
    """How many of the first ``n_points`` path points lie on occupied map-2 cells (for logging)."""
    if path is None or len(path) == 0:
        return 0
    pts = np.asarray(path, dtype=float)[:n_points]
    return int(np.count_nonzero(np.atleast_1d(map2.value_at(pts[:, 0], pts[:, 1])) == OCCUPIED))


def height_profile(
    points_world: np.ndarray,
    path: np.ndarray,
    corridor_halfwidth: float = 0.15,
    ds: float = 0.05,
    length: float = 1.5,
) -> tuple[np.ndarray, np.ndarray]:
    """Maximum point height per arc-length bin along the path.

    Args:
        points_world: (N, 3) world points (the depth camera's cloud, ground included), m.
        path: (M, 2) world path, starting at the robot, m.
        corridor_halfwidth: keep points at most this far (m) from the path polyline.
        ds: bin length along the path, m.
        length: profile length from the path's first point, m.

    Returns:
        (s, z): bin centres (m of arc length from ``path[0]``) and the highest
        point height (m) in each bin, NaN where no point fell. Points behind the
        path's start or past its end (beyond the polyline's ends) are ignored.
    """
    nb = max(1, int(np.ceil(length / ds - 1e-9)))
    s_centres = (np.arange(nb) + 0.5) * ds
    z_max = np.full(nb, np.nan)
    pts = np.asarray(points_world, dtype=float).reshape(-1, 3)
    path = np.asarray(path, dtype=float).reshape(-1, 2)
    if len(pts) == 0 or len(path) < 2:
        return s_centres, z_max
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    arc = np.concatenate([[0.0], np.cumsum(seg)])
    keep_seg = np.searchsorted(arc, length, side="left") + 1  # segments needed to cover `length`
    path = path[: keep_seg + 1]
    arc = arc[: keep_seg + 1]
    good = np.diff(arc) > 1e-12
    a, b = path[:-1][good], path[1:][good]
    arc0 = arc[:-1][good]
    if len(a) == 0:
        return s_centres, z_max
    # Crop to the path's bounding box first (the cloud is large, the profile short).
    lo = path.min(axis=0) - corridor_halfwidth
    hi = path.max(axis=0) + corridor_halfwidth
    box = np.all((pts[:, :2] >= lo) & (pts[:, :2] <= hi), axis=1)
    pts = pts[box]
    if len(pts) == 0:
        return s_centres, z_max
    ab = b - a  # (S, 2)
    l2 = np.einsum("ij,ij->i", ab, ab)
    # Each point against each segment, (N, S), x and y apart (a trailing axis of 2 makes numpy slow).
    rel_x = pts[:, 0:1] - a[None, :, 0]
    rel_y = pts[:, 1:2] - a[None, :, 1]
    t_raw = rel_x * ab[:, 0]
    t_raw += rel_y * ab[:, 1]
    t_raw /= l2
    t = np.clip(t_raw, 0.0, 1.0)
    rel_x -= t * ab[:, 0]  # the offset from the segment's nearest point
    rel_y -= t * ab[:, 1]
    d2 = rel_x * rel_x
    d2 += rel_y * rel_y
    k = np.argmin(d2, axis=1)
    rows = np.arange(len(pts))
    tk, tr = t[rows, k], t_raw[rows, k]
    s = arc0[k] + tk * np.sqrt(l2[k])
    lateral = np.sqrt(d2[rows, k])
    behind = (k == 0) & (tr < 0.0)
    beyond = (k == len(a) - 1) & (tr > 1.0)
    ok = (lateral <= corridor_halfwidth) & ~behind & ~beyond & (s < nb * ds)
    if not ok.any():
        return s_centres, z_max
    idx = np.minimum((s[ok] / ds).astype(np.int64), nb - 1)
    acc = np.full(nb, -np.inf)
    np.maximum.at(acc, idx, pts[ok, 2])
    z_max = np.where(np.isfinite(acc), acc, np.nan)
    return s_centres, z_max


@dataclass(frozen=True)
class ProfileParams:
    """Thresholds of :func:`classify_obstacle` (metres, degrees)."""

    sharp_rise: float = 0.03  # a rise of more than this ...
    sharp_window: float = 0.1  # ... within this much arc length is sharp (an edge)
    max_gap: float = 0.15  # ... or across a run of empty bins up to this long (nothing seen in between)
    max_rise: float = 0.25  # taller edges are walls / cones, not steps
    plateau_tolerance: float = 0.02  # after an edge, the surface stays within this of the edge's top ...
    plateau_min: float = 0.1  # ... for at least this long (or to the profile's end)
    slope_min_deg: float = 4.0  # a gradual rise steeper than this ...
    slope_max_deg: float = 18.0  # ... and not steeper than this ...
    slope_window: float = 0.25  # ... fitted over this arc length ...
    slope_min_rise: float = 0.02  # ... rising at least this much, is a slope


def _edges(s: np.ndarray, z: np.ndarray, p: ProfileParams) -> list[tuple[float, float, float]]:
    """Sharp rises to a plateau: (s_start, s_end, top height) each, in order along s."""
    ds_pair = s[None, :] - s[:, None]  # [i, j] = s_j - s_i
    rise = z[None, :] - z[:, None]
    near = ds_pair <= p.sharp_window + 1e-9
    n = len(s)
    across_gap = np.zeros((n, n), dtype=bool)
    across_gap[np.arange(n - 1), np.arange(1, n)] = ds_pair[np.arange(n - 1), np.arange(1, n)] <= p.max_gap + 1e-9
    pair = (ds_pair > 0) & (near | across_gap) & (rise > p.sharp_rise) & (rise <= p.max_rise)
    i_idx, j_idx = np.nonzero(pair)  # row-major: sorted by i
    if i_idx.size == 0:
        return []
    # Merge overlapping sharp rises into edges (a handful of pairs: a short loop).
    spans: list[list[int]] = []
    for i, j in zip(i_idx.tolist(), j_idx.tolist()):
        if spans and i <= spans[-1][1]:
            spans[-1][1] = max(spans[-1][1], j)
        else:
            spans.append([i, j])
    out = []
    for i0, j0 in spans:
        top = float(np.max(z[i0 : j0 + 1]))
        after = (s > s[j0]) & (s <= s[j0] + p.plateau_min + 1e-9)
        if np.all(z[after] >= top - p.plateau_tolerance):  # a plateau (or the profile's end) follows
            out.append((float(s[i0]), float(s[j0]), top))
    return out


def _max_slope_deg(s: np.ndarray, z: np.ndarray, p: ProfileParams) -> tuple[float, float]:
    """Steepest rising least-squares fit over any ``slope_window`` stretch: (angle deg, rise m)."""
    if len(s) < 3:
        return 0.0, 0.0
    w = (s[None, :] >= s[:, None] - 1e-9) & (s[None, :] <= s[:, None] + p.slope_window + 1e-9)  # window i holds j
    cnt = w.sum(axis=1)
    sx = (w * s).sum(axis=1)
    sz = (w * z).sum(axis=1)
    sxx = (w * s * s).sum(axis=1)
    sxz = (w * s * z[None, :]).sum(axis=1)
    den = cnt * sxx - sx**2
    span = np.where(w, s[None, :], -np.inf).max(axis=1) - s
    ok = (cnt >= 3) & (den > 1e-12) & (span >= 0.6 * p.slope_window)
    if not ok.any():
        return 0.0, 0.0
    slope = np.where(ok, (cnt * sxz - sx * sz) / np.where(ok, den, 1.0), -np.inf)
    k = int(np.argmax(slope))
    # Rise of the gradual section: from its start to the highest point within the window's reach.
    angle = float(np.degrees(np.arctan(slope[k])))
    rise = float(slope[k] * span[k])
    return angle, rise


def classify_obstacle(
    height_profile_s: np.ndarray,
    height_profile_z: np.ndarray,
    params: ProfileParams = ProfileParams(),
) -> ObstacleKind:
    """Classify a surface height profile along the path.

    Args:
        height_profile_s: arc length along the path, m (increasing).
        height_profile_z: surface height, m (NaN bins are ignored).

    Rules (``params``): an edge is a rise of more than ``sharp_rise`` (0.03 m)
    within ``sharp_window`` (0.1 m) of arc length (or between two consecutive
    non-empty bins up to ``max_gap`` apart), no taller than ``max_rise``,
    followed by a plateau (the surface stays within ``plateau_tolerance`` of the
    edge top for ``plateau_min``, or up to the profile's end): a spike that falls
    again (a cone) is no edge. Two edges, the second higher -> STAIR; one edge ->
    STEP; no edge but a gradual rise of ``slope_min_deg`` .. ``slope_max_deg``
    rising at least ``slope_min_rise`` -> SLOPE; else NONE. Descents are NONE.
    """
    s = np.asarray(height_profile_s, dtype=float).reshape(-1)
    z = np.asarray(height_profile_z, dtype=float).reshape(-1)
    ok = np.isfinite(s) & np.isfinite(z)
    s, z = s[ok], z[ok]
    if len(s) < 2:
        return ObstacleKind.NONE
    order = np.argsort(s, kind="stable")
    s, z = s[order], z[order]
    edges = _edges(s, z, params)
    if len(edges) >= 2:
        tops = [e[2] for e in edges]
        if any(t2 > t1 + params.sharp_rise * 0.5 for t1, t2 in zip(tops[:-1], tops[1:])):
            return ObstacleKind.STAIR
        return ObstacleKind.STEP
    if len(edges) == 1:
        return ObstacleKind.STEP
    angle, rise = _max_slope_deg(s, z, params)
    if params.slope_min_deg <= angle <= params.slope_max_deg and rise >= params.slope_min_rise:
        return ObstacleKind.SLOPE
    return ObstacleKind.NONE


def seed_obstacle_ahead(*args, **kwargs) -> bool:
    """Deprecated name of :func:`original_obstacle_ahead` (for one release)."""
    warn_renamed("seed_obstacle_ahead", "original_obstacle_ahead")
    return original_obstacle_ahead(*args, **kwargs)
