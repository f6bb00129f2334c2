"""Progress along a track's centre line (metres of arc length from the spawn)."""

from __future__ import annotations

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

    def project(self, xy: np.ndarray, last_s: float | None = None) -> float:
        """Arc length (m) of the closest centre-line point, within ``window`` of ``last_s`` if given."""
        rel = np.asarray(xy, dtype=float)[:2] - self.start
        t = np.clip(np.einsum("ij,ij->i", rel, self.seg) / self.seg_len**2, 0.0, 1.0)
        d2 = np.sum((rel - t[:, None] * self.seg) ** 2, axis=1)
        s = self.s0 + t * self.seg_len
        if last_s is not None:
            seg_end = self.s0 + self.seg_len
            far = (seg_end < last_s - self.window) | (self.s0 > last_s + self.window)
            d2 = np.where(far, np.inf, d2)
            s = np.clip(s, last_s - self.window, last_s + self.window)
        return float(s[int(np.argmin(d2))])
