"""Parkour-v0's privileged egocentric scan (``observe_scan=True``): terrain, cones and route around the dog.

Read analytically from the track (no ray casting), as legged_gym's "measured heights" are read
from its terrain: a teacher's observation, for agents trained on a CPU (a student then learns
from the depth camera). All of it is in the trunk's *heading frame* (origin under the trunk
centre, x forward along its yaw, y to the left; roll and pitch ignored), m.

``observation["scan"]`` is one float32 vector, in this order:

1. ``heights`` (``pattern.size`` values): :class:`awesomedog_gym.height_scan.HeightScanner` readings at
   the grid points (trunk z - terrain z - nominal height: 0 on level ground at the nominal height,
   -0.1 where a 0.1 m step rises), lateral-major (all forward offsets, back to front, of the
   rightmost row first: :class:`~awesomedog_gym.height_scan.HeightScanPattern`);
2. ``cones`` (``pattern.size`` values): 1.0 where a cone's centre lies in the grid cell around the
   point (a square of side ``cell`` centred on it), else 0.0; same order;
3. ``route`` (``2 * len(route_ahead)`` values): ``(x, y)`` of the track's centre line at each distance of
   ``route_ahead`` m beyond the dog's progress along it (the env's ``progress``; the end of the centre
   line, past the finish, where it runs out): the route the expert follows (its planner's goal is
   the centre line 4 m ahead, :class:`awesomedog_gym.experts.planning.RouteGoal`), never the cones.

With the defaults: 11 x 11 = 121 heights, 121 cone cells, 5 route points: 252 values.
The scan reads the true pose (not the drifting ``pose`` observation): it is privileged.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from awesomedog_gym.height_scan import HeightScanner, HeightScanPattern
from awesomedog_gym.progress import CenterlineProgress
from awesomedog_gym.track import Track

#: Grid spacing, m: 4 cells across the narrowest corridor (0.78 m between cone centres), so each cone
#: wall of it falls in its own cell, and a cone's base (0.145 m) fits in one.
SCAN_CELL = 0.2
#: Forward offsets, m: 0.4 m behind the trunk centre (the hind feet stand at -0.175, swing to about -0.3)
#: to 1.6 m ahead (1.6 s at the gait's ~1 m/s full speed, the time to slow down for a step or a turn).
SCAN_FORWARD = tuple(round(-0.4 + SCAN_CELL * i, 3) for i in range(11))
#: Lateral offsets, m (positive left): +-1.0 m, past the cone walls of the corridors either side (cone centres lie
#: 0.27-0.9 m from the centre line on the course and the generated courses, 0.7-0.8 m typically).
SCAN_LATERAL = tuple(round(-1.0 + SCAN_CELL * i, 3) for i in range(11))
#: Distances ahead along the route, m: near points for the heading, out to the expert's 4 m route lookahead.
ROUTE_AHEAD = (0.5, 1.0, 2.0, 3.0, 4.0)


@dataclass(frozen=True)
class ScanLayout:
    """Where the scan reads: the grid (:class:`HeightScanPattern`, regular with spacing ``cell``) and the route distances."""

    pattern: HeightScanPattern = HeightScanPattern(SCAN_FORWARD, SCAN_LATERAL)
    cell: float = SCAN_CELL
    route_ahead: tuple[float, ...] = ROUTE_AHEAD

    @property
    def size(self) -> int:
        return 2 * self.pattern.size + 2 * len(self.route_ahead)

    def slices(self) -> dict[str, slice]:
        """Where each part lies in the vector: ``heights``, ``cones``, ``route``."""
        n = self.pattern.size
        return {"heights": slice(0, n), "cones": slice(n, 2 * n), "route": slice(2 * n, self.size)}


class ParkourScan:
    """The scan of one env: :meth:`bind` to a track (at every course change), then :meth:`observe` each step."""

    def __init__(self, layout: ScanLayout | None = None) -> None:
        self.layout = layout or ScanLayout()
        offsets = self.layout.pattern.offsets()
        self._fx, self._ly = offsets[:, 0], offsets[:, 1]
        self._forward = np.asarray(self.layout.pattern.forward)
        self._lateral = np.asarray(self.layout.pattern.lateral)
        extent = np.hypot(np.abs(self._forward).max(), np.abs(self._lateral).max()) + self.layout.cell
        self._reach2 = extent * extent  # cones farther than this from the trunk cannot fall in a cell
        self._ahead = np.asarray(self.layout.route_ahead, dtype=float)
        self._out = np.zeros(self.layout.size, dtype=np.float32)

    @property
    def size(self) -> int:
        return self.layout.size

    def bind(self, track: Track, progress: CenterlineProgress) -> None:
        """Read ``track`` (terrain, cones) and its centre line (``progress``: the env's projection of it) from now on."""
        self.scanner = HeightScanner(track.ground_height, self.layout.pattern)
        self._cones = np.asarray(track.cones, dtype=float)[:, :2].reshape(-1, 2)
        self._route = progress

    def cone_cells(self, x: float, y: float, yaw: float) -> np.ndarray:
        """(pattern.size,) 1.0 where a cone centre lies in a point's cell, for a trunk at (x, y) heading ``yaw``."""
        occupied = np.zeros((len(self._lateral), len(self._forward)))
        if len(self._cones):
            rel = self._cones - (x, y)
            near = rel[np.einsum("ij,ij->i", rel, rel) < self._reach2]
            if len(near):
                c, s = math.cos(yaw), math.sin(yaw)
                fx = c * near[:, 0] + s * near[:, 1]
                ly = -s * near[:, 0] + c * near[:, 1]
                i = np.rint((fx - self._forward[0]) / self.layout.cell).astype(int)
                j = np.rint((ly - self._lateral[0]) / self.layout.cell).astype(int)
                inside = (i >= 0) & (i < len(self._forward)) & (j >= 0) & (j < len(self._lateral))
                occupied[j[inside], i[inside]] = 1.0
        return occupied.ravel()

    def route_points(self, x: float, y: float, yaw: float, progress: float) -> np.ndarray:
        """(len(route_ahead), 2) heading-frame (x forward, y left) points of the centre line ``route_ahead`` m beyond ``progress``."""
        r = self._route
        s = np.minimum(progress + self._ahead, r.length)
        k = np.clip(np.searchsorted(r.s0, s, side="right") - 1, 0, len(r.s0) - 1)
        t = np.clip((s - r.s0[k]) / r.seg_len[k], 0.0, 1.0)
        world = r.start[k] + t[:, None] * r.seg[k]
        d = world - (x, y)
        c, sn = math.cos(yaw), math.sin(yaw)
        return np.stack([c * d[:, 0] + sn * d[:, 1], -sn * d[:, 0] + c * d[:, 1]], axis=1)

    def observe(self, position: np.ndarray, rotation: np.ndarray, progress: float) -> np.ndarray:
        """The scan vector (float32, see the module docstring) for a trunk at ``position`` (3,) world m with
        body->world ``rotation`` (3, 3), ``progress`` m along the centre line."""
        yaw = math.atan2(float(rotation[1, 0]), float(rotation[0, 0]))
        x, y = float(position[0]), float(position[1])
        sl = self.layout.slices()
        out = self._out
        out[sl["heights"]] = self.scanner.scan(position, rotation)
        out[sl["cones"]] = self.cone_cells(x, y, yaw)
        out[sl["route"]] = self.route_points(x, y, yaw, progress).ravel()
        return out.copy()
