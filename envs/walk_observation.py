"""Walk-v0's observation: one description of its fields, and the functions built from it.

:data:`FIELDS` is the only description of the layout: each field's name, size, scale, what it
reads and when it is present. :func:`observation_layout` (what a trained model stores),
:func:`observation_dim` and :func:`build_observation` (what the env and the gaits of
:mod:`awesomedog_gym.train.gaits` fill) all derive from it, so the offsets are computed, never
written by hand.

A field's value is ``scale * read(sources)`` (a scale of 1 is not multiplied), stored as
float32. Body frame (x forward, y left, z up) unless noted.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Callable, NamedTuple

import numpy as np

from awesomedog_gym.clipping import clip
from awesomedog_gym.height_scan import HeightScanPattern
from awesomedog_gym.robot import DEFAULT_POSE, LEGS, N_JOINTS, RobotState

TURN_SCALE = 6.0  # the command's turn is observed as turn / 6 (its limit)
HEIGHT_SCAN_SCALE = 5.0  # per m of height-scan reading (a 0.1 m riser reads -0.5)
HEIGHT_SCAN_CLIP = 1.0  # m: readings are clipped to +-1 m before scaling


class ObsSources(NamedTuple):
    """What the observation reads: the robot state, the command ``(speed, turn, amplitude)``, the
    gait phase in [0, 1), the previous action, the scripted gait's targets (rad; residual mode)
    and the mean body yaw rate over the last gait period (rad/s; None where not observed)."""

    state: RobotState
    command: np.ndarray
    phase: float
    prev_action: np.ndarray
    gait_targets: np.ndarray | None
    yaw_rate_cycle: float | None


def phase_features(phase: float) -> tuple[float, float]:
    """The clock features ``(sin 2 pi phase, cos 2 pi phase)``."""
    return math.sin(2 * math.pi * phase), math.cos(2 * math.pi * phase)


def _command(src: ObsSources) -> np.ndarray:
    c = src.command
    return np.array([c[0], c[1] / TURN_SCALE, c[2] - 1.0])


def _height_scan(src: ObsSources) -> np.ndarray:
    scan = src.state.height_scan
    size = HeightScanPattern().size
    if scan is None or np.shape(scan) != (size,):
        raise ValueError(
            f"the observation needs a height scan of {size} readings, but the state carries "
            f"{'none' if scan is None else np.shape(scan)} (RobotState.height_scan is filled for a gait "
            "whose height_scan_pattern is set)"
        )
    return clip(scan, -HEIGHT_SCAN_CLIP, HEIGHT_SCAN_CLIP)


@dataclass(frozen=True)
class ObsField:
    """One field: ``size`` values of ``scale * read(sources)``; ``when``: None (always there),
    ``"residual"`` (``residual=True`` envs) or the Walk-v0 keyword that appends it."""

    name: str
    size: int
    scale: float
    read: Callable[[ObsSources], object]
    when: str | None = None
    doc: str = ""

    def spec(self) -> tuple[str, int, float]:
        """``(name, size, scale)``, as a trained model's metadata stores it."""
        return (self.name, self.size, self.scale)


#: The observation, in order.
FIELDS: tuple[ObsField, ...] = (
    ObsField("joint_pos", N_JOINTS, 1.0, lambda s: s.state.joint_pos - DEFAULT_POSE, doc="minus DEFAULT_POSE, rad"),
    ObsField("joint_vel", N_JOINTS, 0.1, lambda s: s.state.joint_vel, doc="rad/s"),
    ObsField("lin_vel", 3, 1.0, lambda s: s.state.lin_vel, doc="m/s"),
    ObsField("ang_vel", 3, 0.25, lambda s: s.state.ang_vel, doc="rad/s"),
    ObsField("gravity", 3, 1.0, lambda s: s.state.gravity, doc="unit vector"),
    ObsField("command", 3, 1.0, _command, doc="speed, turn / 6, amplitude - 1"),
    ObsField("phase", 2, 1.0, lambda s: phase_features(s.phase), doc="sin 2 pi phase, cos 2 pi phase"),
    ObsField("prev_action", N_JOINTS, 1.0, lambda s: s.prev_action, doc="the previous action"),
    ObsField(
        "gait_targets",
        N_JOINTS,
        1.0,
        lambda s: s.gait_targets - DEFAULT_POSE,
        when="residual",
        doc="the scripted gait's targets minus DEFAULT_POSE, rad",
    ),
    ObsField(
        "foot_contact",
        len(LEGS),
        1.0,
        lambda s: s.state.foot_contact,
        when="observe_foot_contact",
        doc="1.0 where the foot touches, LEGS order",
    ),
    ObsField(
        "height_scan",
        HeightScanPattern().size,
        HEIGHT_SCAN_SCALE,
        _height_scan,
        when="observe_height_scan",
        doc="clip(h, -1, 1) of the height-scan readings h, m",
    ),
    ObsField(
        "yaw_rate_cycle",
        1,
        0.25,
        lambda s: s.yaw_rate_cycle,
        when="observe_yaw_rate_cycle",
        doc="mean body yaw rate over the last gait period, rad/s",
    ),
)
_BY_NAME = {f.name: f for f in FIELDS}
#: The optional fields' ``(name, size, scale)``, keyed by the Walk-v0 keyword that appends each,
#: in layout order (the order of :func:`observation_layout`'s flags).
OPTIONAL_FIELDS: dict[str, tuple[str, int, float]] = {f.when: f.spec() for f in FIELDS if f.when not in (None, "residual")}
#: The fields every observation has, as ``(name, size, scale)``.
OBS_FIELDS: tuple[tuple[str, int, float], ...] = tuple(f.spec() for f in FIELDS if f.when is None)
RESIDUAL_FIELD = _BY_NAME["gait_targets"].spec()
CONTACT_FIELD = _BY_NAME["foot_contact"].spec()
HEIGHT_SCAN_FIELD = _BY_NAME["height_scan"].spec()
YAW_RATE_CYCLE_FIELD = _BY_NAME["yaw_rate_cycle"].spec()


@lru_cache(maxsize=None)
def _active(residual: bool, foot_contact: bool, height_scan: bool, yaw_rate_cycle: bool) -> tuple[tuple[int, int, ObsField], ...]:
    """The fields present with these flags, with their (start, stop) offsets."""
    on = {
        None: True,
        "residual": residual,
        "observe_foot_contact": foot_contact,
        "observe_height_scan": height_scan,
        "observe_yaw_rate_cycle": yaw_rate_cycle,
    }
    out, k = [], 0
    for f in FIELDS:
        if on[f.when]:
            out.append((k, k + f.size, f))
            k += f.size
    return tuple(out)


def observation_layout(
    residual: bool, foot_contact: bool = False, height_scan: bool = False, yaw_rate_cycle: bool = False
) -> list[tuple[str, int, float]]:
    """The observation's fields ``(name, size, scale)`` in order."""
    return [f.spec() for _, _, f in _active(bool(residual), bool(foot_contact), bool(height_scan), bool(yaw_rate_cycle))]


def observation_dim(residual: bool, foot_contact: bool = False, height_scan: bool = False, yaw_rate_cycle: bool = False) -> int:
    fields = _active(bool(residual), bool(foot_contact), bool(height_scan), bool(yaw_rate_cycle))
    return fields[-1][1]


def field_slice(
    name: str, residual: bool, foot_contact: bool = False, height_scan: bool = False, yaw_rate_cycle: bool = False
) -> slice:
    """Where field ``name`` lies in the observation with these flags (``KeyError`` if absent)."""
    for start, stop, f in _active(bool(residual), bool(foot_contact), bool(height_scan), bool(yaw_rate_cycle)):
        if f.name == name:
            return slice(start, stop)
    raise KeyError(f"no field {name!r} in this observation layout")


def layout_has(layout: list, field: str) -> bool:
    """Whether a stored observation layout (list of ``[name, size, scale]``) has the field ``field``
    (``"foot_contact"``, ``"height_scan"``, ...)."""
    return any(f[0] == field for f in layout)


def observed_options(layout: list) -> dict[str, bool]:
    """Which optional fields a stored observation layout has, keyed by the Walk-v0 keyword that
    appends each (:data:`OPTIONAL_FIELDS` order, so ``observation_layout(residual, *options.values())``)."""
    return {keyword: layout_has(layout, field[0]) for keyword, field in OPTIONAL_FIELDS.items()}


def build_observation(
    state: RobotState,
    command: np.ndarray,
    phase: float,
    prev_action: np.ndarray,
    gait_targets: np.ndarray | None = None,
    out: np.ndarray | None = None,
    foot_contact: bool = False,
    height_scan: bool = False,
    yaw_rate_cycle: float | None = None,
) -> np.ndarray:
    """The Walk-v0 observation (:data:`FIELDS`) of a state, command, phase and previous action.

    ``gait_targets``: the scripted gait's targets (residual envs; None: no such field);
    ``foot_contact``: append the four touch flags (``observe_foot_contact=True`` envs);
    ``height_scan``: then the state's height scan (``observe_height_scan=True`` envs);
    ``yaw_rate_cycle``: then this mean body yaw rate over the last gait period, rad/s
    (``observe_yaw_rate_cycle=True`` envs; None: no such field). ``out``: a float32 array to fill."""
    fields = _active(gait_targets is not None, bool(foot_contact), bool(height_scan), yaw_rate_cycle is not None)
    if out is None:
        out = np.empty(fields[-1][1], dtype=np.float32)
    src = ObsSources(state, command, phase, prev_action, gait_targets, yaw_rate_cycle)
    for start, stop, f in fields:
        value = f.read(src)
        out[start:stop] = value if f.scale == 1.0 else f.scale * value
    return out


class PeriodMean:
    """The mean of the last ``n`` values pushed (of all of them while fewer than ``n`` were): a
    gait-period average of a signal sampled once per control step."""

    def __init__(self, n: int) -> None:
        if n < 1:
            raise ValueError(f"a period mean needs n >= 1 samples, got {n}")
        self.values = np.zeros(int(n))
        self.count = 0

    def reset(self) -> None:
        self.values[:] = 0.0
        self.count = 0

    def push(self, value: float) -> float:
        """Add ``value``; return the mean of the last ``n`` values."""
        self.count += 1
        self.values[self.count % len(self.values)] = value
        return float(self.values.sum()) / min(self.count, len(self.values))


def gait_period_steps(phase_period: float, dt: float) -> int:
    """Control steps of ``dt`` s in one gait period of ``phase_period`` s (at least 1)."""
    return max(1, int(round(phase_period / dt)))
