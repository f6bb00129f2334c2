"""Planar rigid motions (SE(2)) and their weighted least-squares fit to matched point pairs.

World frame: x east, y north, metres; angles rad, counter-clockwise from +x.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Se2Estimate:
    """A planar rigid motion: rotate by ``dyaw`` (rad) about a centre, then translate by (dx, dy) (m)."""

    dx: float
    dy: float
    dyaw: float
    matches: int  # cones it was fitted to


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
