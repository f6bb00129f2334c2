"""Arc lengths along a planned path, computed once per path.

The expert's stages read the plan's path (N, 2) world m several times per control step (the
detector's window, the waypoint, the bend and narrow-passage limits, the climb exit), each
needing the distance along it; the path changes only when the planner replans. The planner
hands out its paths read-only, and for a read-only path the segment lengths and the arc lengths
from its first point are kept for the last path seen (one entry, holding the array so its memory
cannot be reused by another): the same values, bit for bit, as computing them on every call.
"""

from __future__ import annotations

import numpy as np

_last: tuple[np.ndarray, tuple, np.ndarray, np.ndarray] | None = None  # (path, memory key, segment lengths, arc)


def _key(path: np.ndarray) -> tuple:
    return (path.__array_interface__["data"][0], path.shape, path.strides)


def _measure(path: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    lengths = np.linalg.norm(np.diff(path, axis=0), axis=1)
    return lengths, np.concatenate([[0.0], np.cumsum(lengths)])


def _kept(path: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The segment lengths (N - 1,) and the arc from the first point (N,) of ``path`` (N, 2), m:
    kept for a read-only path (any view of the same memory, shape and strides)."""
    global _last
    if path.flags.writeable:
        return _measure(path)
    last = _last  # one read: another thread may replace the entry meanwhile
    if last is not None and (last[0] is path or last[1] == _key(path)):
        return last[2], last[3]
    lengths, arc = _measure(path)
    lengths.setflags(write=False)
    arc.setflags(write=False)
    _last = (path, _key(path), lengths, arc)
    return lengths, arc


def arc_lengths(path: np.ndarray, start: int = 0) -> np.ndarray:
    """(N - start,) m: the distance along ``path`` (N, 2) m from its point ``start`` to each point
    from there on (0 first; for ``start`` 0 kept for a read-only path, and read-only then)."""
    lengths, arc = _kept(path)
    if start == 0:
        return arc
    return np.concatenate([[0.0], np.cumsum(lengths[start:])])
