"""Traffic cones as landmarks: the cones fitted among a frame's steep points, and the map of them.

A blob of steep points (:class:`BlobGrid`) whose points lie on a traffic cone's surface (the
world's ``CONE_SIDES``-gon, :func:`cone_radius`) gives that cone's centre to a millimetre even
from the half the camera sees (:func:`fit_cones`); :class:`ConeMap` keeps the cones mapped so
far. World frame: x east, y north, z up, metres; angles rad, counter-clockwise from +x.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from awesomedog_gym.experts.surfaces import LOWEST_OBSTACLE
from awesomedog_gym.track import ConeShape
from awesomedog_gym.world import CONE_SIDES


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
