"""Walk-v0's terrain: generated height profiles along y, compiled into one world each.

:func:`make_terrain` is a pure function of its random generator: a track whose boxes and ramps
span the whole floor in x (so the ground under a point depends on its y only) and its height
profile ``(ys, zs)`` along y. Kinds:

- ``"flat"``: the bare floor;
- ``"steps"``: platforms 0.6-1.6 m long in y on both sides of the spawn, whose heights change
  by 0.02 m to ``max_step_height`` up or down from one to the next (heights kept within [0, 0.3] m);
- ``"slopes"``: humps of a ramp up, a plateau and a ramp down, ramps tilted 3 degrees to
  ``max_slope_deg``, peaks up to 0.3 m.

:class:`TerrainVariant` is one compiled terrain: its :class:`~awesomedog_gym.physics.DogPhysics`,
ground function, height scanner and the nominal dynamics that randomisation scales
(:mod:`awesomedog_gym.envs.walk_randomization`). World frame: x east, y north, z up, metres.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from awesomedog_gym.envs.walk_randomization import DynamicsFactors, NominalDynamics, apply_dynamics
from awesomedog_gym.height_scan import HeightScanner
from awesomedog_gym.physics import DogPhysics
from awesomedog_gym.robot import LEGS, RobotReader
from awesomedog_gym.track import Bounds, Box, FinishLine, Pose2D, Ramp, Track
from awesomedog_gym.world import build_world

TERRAIN_KINDS = ("flat", "steps", "slopes")


def _profile_track(name: str, boxes: list[Box], ramps: list[Ramp], y_lo: float, y_hi: float, half_x: float) -> Track:
    return Track(
        name=name,
        cones=np.zeros((0, 3)),
        boxes=tuple(boxes),
        ramps=tuple(ramps),
        spawn=Pose2D(0.0, 0.0, math.pi / 2),
        finish=FinishLine.northward(-half_x, half_x, y_hi + 100.0),  # never reached
        bounds=Bounds(-half_x, half_x, y_lo, y_hi),
        centerline=np.array([[0.0, y_lo], [0.0, y_hi]]),
        description=f"Walk-v0 terrain ({name})",
    )


def make_terrain(
    kind: str,
    rng: np.random.Generator,
    max_step_height: float = 0.1,
    max_slope_deg: float = 10.0,
    half_x: float = 16.0,
    y_lo: float = -16.0,
    y_hi: float = 28.0,
) -> tuple[Track, np.ndarray, np.ndarray]:
    """A terrain track of ``kind`` ("flat", "steps", "slopes") and its height profile ``(ys, zs)`` along y."""
    boxes: list[Box] = []
    ramps: list[Ramp] = []
    # profile points (y, z), increasing y; a step is two points at the same y
    prof_pos: list[tuple[float, float]] = [(0.0, 0.0)]
    prof_neg: list[tuple[float, float]] = [(0.0, 0.0)]
    for direction, limit, prof in ((1.0, y_hi - 1.0, prof_pos), (-1.0, -y_lo - 1.0, prof_neg)):
        d = float(rng.uniform(1.0, 2.0))  # distance of the first obstacle from the spawn
        prof.append((d, 0.0))
        if kind == "steps":
            h = 0.0
            while d < limit:
                length = float(rng.uniform(0.6, 1.6))
                dh = float(rng.uniform(0.02, max_step_height))
                up = (h + dh <= 0.3) and (h - dh < 0.0 or rng.random() < 0.6)
                h = h + dh if up else h - dh
                a, b = d, min(d + length, limit)
                if h > 1e-6:
                    lo, hi = sorted((direction * a, direction * b))
                    boxes.append(Box(f"step{len(boxes)}", -half_x, half_x, lo, hi, h))
                prof.append((a, prof[-1][1]))
                prof.append((a, h))
                prof.append((b, h))
                d = b
            prof.append((d, 0.0))
        elif kind == "slopes":
            while d + 4.0 < limit:
                up_ang = math.radians(float(rng.uniform(3.0, max_slope_deg)))
                down_ang = math.radians(float(rng.uniform(3.0, max_slope_deg)))
                peak = float(rng.uniform(0.05, 0.3))
                run_up, run_down = peak / math.tan(up_ang), peak / math.tan(down_ang)
                plateau = float(rng.uniform(0.3, 1.5))
                y0, y1 = d, d + run_up
                y2, y3 = y1 + plateau, y1 + plateau + run_down
                if y3 > limit:
                    break
                s = direction
                ramps.append(
                    Ramp(f"ramp{len(ramps)}", -half_x, half_x, s * y0, s * y1, 0.0, peak)
                    if s > 0
                    else Ramp(f"ramp{len(ramps)}", -half_x, half_x, s * y1, s * y0, peak, 0.0)
                )
                lo, hi = sorted((s * y1, s * y2))
                boxes.append(Box(f"plateau{len(boxes)}", -half_x, half_x, lo, hi, peak))
                ramps.append(
                    Ramp(f"ramp{len(ramps)}", -half_x, half_x, s * y2, s * y3, peak, 0.0)
                    if s > 0
                    else Ramp(f"ramp{len(ramps)}", -half_x, half_x, s * y3, s * y2, 0.0, peak)
                )
                prof += [(y0, 0.0), (y1, peak), (y2, peak), (y3, 0.0)]
                gap = float(rng.uniform(0.5, 1.5))
                prof.append((y3 + gap, 0.0))
                d = y3 + gap
        elif kind != "flat":
            raise ValueError(f"terrain kind must be one of flat, steps, slopes, got {kind!r}")
    pts = [(-y, z) for y, z in reversed(prof_neg)] + prof_pos[1:]
    ys = np.array([p[0] for p in pts], dtype=float)
    zs = np.array([p[1] for p in pts], dtype=float)
    return _profile_track(kind, boxes, ramps, y_lo, y_hi, half_x), ys, zs


class TerrainVariant:
    """One compiled terrain of ``kind``: the physics, the ground profile (``ys``, ``zs``), the height
    scanner, the foot sites, the joint ranges and the nominal dynamics that randomisation scales."""

    def __init__(self, kind: str, track: Track, ys: np.ndarray, zs: np.ndarray, timestep: float) -> None:
        self.kind = kind
        self.track = track
        self.ys, self.zs = ys, zs
        self.scanner = HeightScanner(lambda x, y: np.interp(y, ys, zs))  # the terrain depends on y only
        model, self.ids = build_world(track, timestep=timestep)
        self.physics = DogPhysics(model)
        self.nominal = NominalDynamics.from_model(model, self.ids)
        self.foot_sites = np.array([mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, f"{leg}_foot") for leg in LEGS])
        self.ctrl_low, self.ctrl_high = model.actuator_ctrlrange.T.copy()

    def ground(self, y: float) -> float:
        """Terrain height (m) at world y."""
        return float(np.interp(y, self.ys, self.zs))

    def randomise(self, factors: DynamicsFactors) -> None:
        """Scale friction, trunk mass and gains from the nominal values (:func:`apply_dynamics`)."""
        apply_dynamics(self.physics.model, self.nominal, factors)

    # The physics' parts, for short.
    @property
    def model(self) -> mujoco.MjModel:
        return self.physics.model

    @property
    def data(self) -> mujoco.MjData:
        return self.physics.data

    @property
    def reader(self) -> RobotReader:
        return self.physics.reader

    @property
    def root_qpos(self) -> int:
        return self.physics.root_qpos

    @property
    def root_dof(self) -> int:
        return self.physics.root_dof
