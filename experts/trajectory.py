"""Waypoint selection on the planned path (stack.md section 6, FOLLOW_PATH).

World frame: x east, y north, metres. The original's waypoint carried the state in
its z component; :class:`Waypoint` has a typed ``state`` and keeps ``z`` as
that state's integer for fidelity.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from awesomedog_gym.experts.path_arc import arc_lengths
from awesomedog_gym.experts.state_machine import State

REACHED_RADIUS = 0.2


@dataclass(frozen=True)
class Waypoint:
    """A target point (world m) and the state it was selected in."""

    x: float
    y: float
    state: State = State.FOLLOW_PATH

    @property
    def z(self) -> int:
        """The original's encoding: the state's integer in the waypoint's z."""
        return int(self.state)

    @property
    def xy(self) -> np.ndarray:
        return np.array([self.x, self.y])

    def reached(self, position_xy: np.ndarray | tuple[float, float], radius: float = REACHED_RADIUS) -> bool:
        """True within ``radius`` m (the original: 0.2 m)."""
        p = np.asarray(position_xy, dtype=float)
        return bool(np.hypot(self.x - p[0], self.y - p[1]) <= radius)


def select_waypoint(
    path: np.ndarray,
    position_xy: np.ndarray | tuple[float, float],
    heading_xy: np.ndarray | tuple[float, float] | None,
    min_ahead: float = 0.4,
    max_ahead: float = 1.0,
    state: State = State.FOLLOW_PATH,
    behind_cos: float = -0.5,
    reached_radius: float = REACHED_RADIUS,
) -> Waypoint:
    """Pick the target on ``path`` (N, 2) for a robot at ``position_xy`` moving along ``heading_xy``.

    From the path point nearest the robot onwards (and within ``2 * max_ahead``
    m of arc length of it, so a path folding back past a cone wall is not cut),
    the first point whose distance from the robot lies in [``min_ahead``,
    ``max_ahead``] m and whose direction is not far behind the heading
    (cos of the angle >= ``behind_cos``, i.e. within +-120 deg) is the target.
    Otherwise "a point just ahead": the first later path point farther than
    ``reached_radius``, else the path's last point. ``heading_xy`` None or zero
    skips the direction test.
    """
    p = np.asarray(path, dtype=float).reshape(-1, 2)
    if len(p) == 0:
        raise ValueError("select_waypoint needs a non-empty path")
    pos = np.asarray(position_xy, dtype=float).reshape(2)
    rel = p - pos
    dist = np.hypot(rel[:, 0], rel[:, 1])
    k0 = int(np.argmin(dist))
    arc = arc_lengths(p)
    later = (np.arange(len(p)) >= k0) & (arc - arc[k0] <= 2.0 * max_ahead + 1e-9)
    ok_dir = np.ones(len(p), dtype=bool)
    if heading_xy is not None:
        h = np.asarray(heading_xy, dtype=float).reshape(2)
        hn = float(np.hypot(h[0], h[1]))
        if hn > 1e-9:
            cos = (rel @ h) / (hn * np.where(dist > 0, dist, 1.0))  # hn > 0, zero distances replaced
            ok_dir = cos >= behind_cos
    cand = np.nonzero(later & ok_dir & (dist >= min_ahead) & (dist <= max_ahead))[0]
    if cand.size:
        k = int(cand[0])
    else:
        ahead = np.nonzero((np.arange(len(p)) > k0) & (dist > reached_radius))[0]
        k = int(ahead[0]) if ahead.size else len(p) - 1
    return Waypoint(float(p[k, 0]), float(p[k, 1]), state)
