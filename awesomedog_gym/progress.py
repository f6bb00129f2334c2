"""Progress along a track's centre line (metres of arc length from the spawn)."""

from __future__ import annotations

from bisect import bisect_left, bisect_right
from itertools import accumulate

import numpy as np


class CenterlineProgress:
    """Projects world (x, y) onto a polyline; the search is windowed around the last progress
    so that corridors lying side by side (the course folds back on itself) never swap."""

    def __init__(self, centerline: np.ndarray, window: float = 1.5) -> None:
        pts = np.asarray(centerline, dtype=float)
        self.start = pts[:-1]
        self.seg = np.diff(pts, axis=0)
        self.seg_len = np.linalg.norm(self.seg, axis=1)
        self.s0 = np.concatenate([[0.0], np.cumsum(self.seg_len)[:-1]])
        self.length = float(self.seg_len.sum())
        self.window = window
        # Plain-float copies for the per-step scalar path, and the segments' start and end arc lengths
        # (both increasing) to find the ones within the window by bisection.
        self._segments = [
            (float(a[0]), float(a[1]), float(d[0]), float(d[1]), float(length), float(s0))
            for a, d, length, s0 in zip(self.start, self.seg, self.seg_len, self.s0)
        ]
        self._seg_starts = [seg[5] for seg in self._segments]
        self._seg_ends = list(accumulate((seg[5] + seg[4] for seg in self._segments), max))  # kept non-decreasing

    def project(self, xy: np.ndarray, last_s: float | None = None) -> float:
        """Arc length (m) of the closest centre-line point, within ``window`` of ``last_s`` if given."""
        if last_s is not None:
            return self.project_near(float(xy[0]), float(xy[1]), last_s)
        rel = np.asarray(xy, dtype=float)[:2] - self.start
        t = np.clip(np.einsum("ij,ij->i", rel, self.seg) / self.seg_len**2, 0.0, 1.0)
        d2 = np.sum((rel - t[:, None] * self.seg) ** 2, axis=1)
        s = self.s0 + t * self.seg_len
        return float(s[int(np.argmin(d2))])

    def project_near(self, x: float, y: float, last_s: float) -> float:
        """:meth:`project` of the point (x, y) (world, m; Python floats) within ``window`` of ``last_s``."""
        lo, hi = last_s - self.window, last_s + self.window
        best_d2, best_s = float("inf"), last_s
        # only the segments from the first whose end reaches lo to the last starting by hi can pass the
        # test below (the bounds are conservative, the test decides, in the segments' order)
        first, stop = bisect_left(self._seg_ends, lo), bisect_right(self._seg_starts, hi)
        for ax, ay, dx, dy, length, s0 in self._segments[first:stop]:
            if s0 + length < lo or s0 > hi:
                continue
            t = ((x - ax) * dx + (y - ay) * dy) / (length * length)
            t = 0.0 if t < 0.0 else (1.0 if t > 1.0 else t)
            ex, ey = x - ax - t * dx, y - ay - t * dy
            d2 = ex * ex + ey * ey
            if d2 < best_d2:
                best_d2, best_s = d2, min(max(s0 + t * length, lo), hi)
        return best_s
