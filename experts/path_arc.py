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
    """The segment lengths and the arc from the first point of ``path``: kept for a read-only path."""
    global _last
    if path.flags.writeable:
        return _measure(path)
    if _last is not None and (_last[0] is path or _last[1] == _key(path)):
        return _last[2], _last[3]
    lengths, arc = _measure(path)
    lengths.setflags(write=False)
    arc.setflags(write=False)
    _last = (path, _key(path), lengths, arc)
    return lengths, arc


def segment_lengths(path: np.ndarray) -> np.ndarray:
    """(N - 1,) m: the length of each of the polyline's segments ``path[k] -> path[k + 1]``
    (``path`` (N, 2) m). Kept for a read-only ``path`` (any view of the same memory and shape)."""
    return _kept(path)[0]


def arc_lengths(path: np.ndarray, start: int = 0) -> np.ndarray:
    """(N - start,) m: the distance along ``path`` (N, 2) m from its point ``start`` to each point
    from there on (0 first; for ``start`` 0 kept for a read-only path, and read-only then)."""
    lengths, arc = _kept(path)
    if start == 0:
        return arc
    return np.concatenate([[0.0], np.cumsum(lengths[start:])])
