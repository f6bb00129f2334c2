"""Height scan: the terrain's height at fixed points around the trunk, as a downward ray-cast scanner reads it.

The points lie on a grid in the trunk's *heading frame*: origin under the trunk centre, x
forward along the trunk's yaw, y to the left; roll and pitch are ignored (the scanner is
gimballed, as the height scanners of legged-robot RL are). Each reading is

    trunk height (world z) - terrain height at the point - NOMINAL_HEIGHT   (m)

so it is 0 standing at the nominal height on level ground, negative where the ground
rises (a riser up ahead reads -0.1 for a 0.1 m step) and positive where it drops.

The terrain is the floor, boxes and ramps (what a downward ray from above hits first,
cones excluded: cones are obstacles for the planner, not ground to stand on), given by a
vectorised height function ``height_fn(x, y) -> z`` in world metres:
:meth:`awesomedog_gym.track.Track.ground_height` on the course, Walk-v0's height profile
there. It is a simulated sensor with perfect knowledge of the terrain, not the output of
the mapping stack.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from awesomedog_gym.robot import HIP_Y, NOMINAL_HEIGHT

HeightFn = Callable[[np.ndarray, np.ndarray], np.ndarray]

DEFAULT_FORWARD = (-0.3, -0.2, -0.1, 0.0, 0.1, 0.2, 0.3, 0.4, 0.5)  # m along the heading; feet are at +-0.175
DEFAULT_LATERAL = (HIP_Y, -HIP_Y)  # m to the left: under the left and the right legs


@dataclass(frozen=True)
class HeightScanPattern:
    """Where the scan reads: ``forward`` x ``lateral`` offsets (m) in the heading frame.

    Points are ordered lateral-major: all ``forward`` offsets (back to front as given) of
    the first ``lateral`` row, then the next row."""

    forward: tuple[float, ...] = DEFAULT_FORWARD
    lateral: tuple[float, ...] = DEFAULT_LATERAL

    def __post_init__(self) -> None:
        for name in ("forward", "lateral"):
            values = tuple(float(v) for v in getattr(self, name))
            if not values or not all(math.isfinite(v) and abs(v) <= 5.0 for v in values):
                raise ValueError(
                    f"height scan {name} offsets must be a non-empty list of finite metres within 5 m, "
                    f"got {list(getattr(self, name))}"
                )
            object.__setattr__(self, name, values)

    @property
    def size(self) -> int:
        return len(self.forward) * len(self.lateral)

    def offsets(self) -> np.ndarray:
        """(size, 2) points (x forward, y left) in the heading frame, m."""
        fx, ly = np.meshgrid(np.asarray(self.forward), np.asarray(self.lateral))
        return np.stack([fx.ravel(), ly.ravel()], axis=1)

    def to_dict(self) -> dict[str, list[float]]:
        return {"forward": list(self.forward), "lateral": list(self.lateral)}

    @classmethod
    def from_dict(cls, raw: Any) -> "HeightScanPattern":
        if not isinstance(raw, dict) or set(raw) != {"forward", "lateral"}:
            raise ValueError(f"a height scan pattern is {{'forward': [...], 'lateral': [...]}}, got {raw!r}")
        return cls(tuple(raw["forward"]), tuple(raw["lateral"]))


class HeightScanner:
    """Reads a :class:`HeightScanPattern` from a terrain height function (see the module docstring)."""

    def __init__(self, height_fn: HeightFn, pattern: HeightScanPattern | None = None) -> None:
        self.height_fn = height_fn
        self.pattern = pattern if pattern is not None else HeightScanPattern()
        offsets = self.pattern.offsets()
        self._fx, self._ly = offsets[:, 0].copy(), offsets[:, 1].copy()

    @property
    def size(self) -> int:
        return self.pattern.size

    def points(self, position: np.ndarray, rotation: np.ndarray) -> np.ndarray:
        """(size, 2) world x, y of the scan points for a trunk at ``position`` (3,) with body->world ``rotation`` (3, 3)."""
        hx, hy = float(rotation[0, 0]), float(rotation[1, 0])  # the body x axis, projected on the ground
        norm = math.hypot(hx, hy)
        c, s = (hx / norm, hy / norm) if norm > 1e-6 else (1.0, 0.0)
        x = position[0] + c * self._fx - s * self._ly
        y = position[1] + s * self._fx + c * self._ly
        return np.stack([x, y], axis=1)

    def scan(self, position: np.ndarray, rotation: np.ndarray) -> np.ndarray:
        """The readings (size,) in m, float64: trunk z - terrain z - NOMINAL_HEIGHT at each point."""
        pts = self.points(position, rotation)
        ground = np.asarray(self.height_fn(pts[:, 0], pts[:, 1]), dtype=float)
        return float(position[2]) - NOMINAL_HEIGHT - ground
