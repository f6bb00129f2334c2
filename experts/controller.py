"""The original stack's controller (report section 5, stack.md section 7).

World frame: x east, y north, metres. Output: the course's gait command
``(speed, turn, amplitude)``: speed in [-1, 1] (about m/s, negative walks
backwards), turn positive = CLOCKWISE (the course's convention), amplitude 1
nominal.

DEFAULT mode tracks a target point, with ``d = target - position`` and ``v``
the heading vector (the velocity in the original, ``heading_source="velocity"``;
the yaw's unit vector by default, ``"yaw"``):

* speed = clamp(8 |d|, 0.2, 1.0); 0 (and no turn) when |d| < 0.01;
* cross = v x d: positive = target to the left = turn counter-clockwise, so
  ``turn = -sign(cross) * magnitude``;
* magnitude = (4 + s) (1.3 - |cos theta|), s = min(4 |d|^2, 3) + 0.05 / (|d|^2 + 0.01);
* cos theta < 0.8: speed 0.1 and turn hard: magnitude at least ``hard_turn``
  (6, the original's turn-on-the-spot rate; None = the formula alone). A target
  straight behind (cross 0) turns counter-clockwise.

The fixed modes send constant commands (``ORIGINAL_FIXED_COMMANDS``; the expert's:
``DEFAULT_FIXED_COMMANDS``).

:class:`ControllerConfig` holds every value, with one default each (the expert's);
:data:`ORIGINAL_CONTROLLER` is the original stack's law and commands.

``law="tuned"`` (ours, measured on our dog's gait, whose yaw rate saturates near 0.9
rad/s at |turn| 6 and whose turning radius at full speed is over 1.5 m) replaces the
DEFAULT-mode law by a heading P-law that slows down in turns, so the dog does not run
wide into the cone walls at corners:

* theta = atan2(heading x offset, cos of the angle between them), positive = target to the left:
  the cross product is not divided by the target's distance, so theta is the angle to the target
  only for a target 1 m away; for the waypoint's 0.3-0.6 m it is compressed, atan2(d sin a, cos a)
  for a target at distance d and angle a (and times the speed with ``heading_source="velocity"``);
* turn = clamp(-turn_gain * theta, -max_turn, max_turn);
* speed = max_speed * clamp((cos theta - slow_cos) / (1 - slow_cos), 0, 1), at least
  ``min_speed`` when the target is within 60 degrees of the heading, else 0 (turn on the spot).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any, Literal

import numpy as np

from awesomedog_gym.angles import wrap_angle
from awesomedog_gym.control import Command
from awesomedog_gym.experts.state_machine import Mode, turn_mode
from awesomedog_gym.experts.typed_config import FROM_PLAIN, TO_PLAIN
from awesomedog_gym.renamed import module_getattr, renamed_value

LAWS = ("original", "tuned")

#: The original's fixed modes as [speed, turn, amplitude]; UPSTAIR_FORWARD is ours (climb_backwards=False).
ORIGINAL_FIXED_COMMANDS: dict[Mode, Command] = {
    Mode.CLOCKWISE_TURN: Command(0.0, 6.0, 1.0),
    Mode.COUNTERCLOCKWISE_TURN: Command(0.0, -6.0, 1.0),
    Mode.UPSTAIR: Command(-1.0, 0.0, 1.4),
    Mode.SLOPE: Command(1.0, 0.0, 1.2),
    Mode.STOP: Command(0.0, 0.0, 1.0),
    Mode.UPSTAIR_FORWARD: Command(1.0, 0.0, 1.4),
}

#: The expert's fixed modes: the original's, but SLOPE at speed 0.6 (the hump's amplitude 1.2 is the
#: original's; our trot keeps its feet on the ramp at 0.6 m/s, not at the original's 1.0).
DEFAULT_FIXED_COMMANDS: dict[Mode, Command] = {**ORIGINAL_FIXED_COMMANDS, Mode.SLOPE: Command(0.6, 0.0, 1.2)}


def _finite_numbers(value: Any, n: int) -> bool:
    """Whether ``value`` is a list or tuple of ``n`` finite real numbers (bools excluded)."""
    return (
        isinstance(value, (list, tuple))
        and len(value) == n
        and all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in value)
    )


def merge_fixed_commands(
    base: dict[Mode, Command], overrides: Any, where: str = "controller.fixed_commands"
) -> dict[Mode, Command]:
    """``base`` with some fixed-mode commands replaced: ``overrides`` maps a mode (a ``Mode`` or
    its name, e.g. ``"UPSTAIR_FORWARD"``) to a ``Command`` or ``[speed, turn, amplitude]``;
    ``where`` names the field in errors."""
    if not isinstance(overrides, dict):
        raise ValueError(f"{where} overrides must be an object of mode: [speed, turn, amplitude], got {overrides!r}")
    merged = dict(base)
    for key, value in overrides.items():
        try:
            mode = key if isinstance(key, Mode) else Mode[str(key)]
        except KeyError:
            raise ValueError(
                f"{where}: unknown mode {key!r}; modes: {', '.join(m.name for m in Mode if m is not Mode.DEFAULT)}"
            ) from None
        if mode is Mode.DEFAULT:
            raise ValueError(f"{where}: DEFAULT is the tracking law, not a fixed command")
        if not isinstance(value, Command):
            if not _finite_numbers(value, 3):
                raise ValueError(f"{where}[{mode.name}] must be [speed, turn, amplitude] (finite numbers), got {value!r}")
            value = Command(*(float(v) for v in value))
        merged[mode] = value
    return merged


def _fixed_commands_plain(commands: dict[Mode, Command]) -> dict[str, list[float]]:
    return {mode.name: [c.speed, c.turn, c.amplitude] for mode, c in commands.items()}


@dataclass(frozen=True)
class ControllerConfig:
    """The waypoint law and the fixed modes' commands (see the module docstring for the laws).

    Speeds are gait speed commands (about m/s), turns gait turn commands (positive clockwise,
    |turn| 6 is the gait's turn-on-the-spot rate), distances m. The defaults are the expert's
    (the ``tuned`` law); :data:`ORIGINAL_CONTROLLER` is the original stack's.
    """

    law: Literal["original", "tuned"] = "tuned"
    """DEFAULT mode's law: "original" (the original's formula) or "tuned" (a heading P-law that
    slows in turns: our trot's yaw rate saturates near 0.9 rad/s and its turning radius at full
    speed is over 1.5 m, wider than the course's 0.78 m corridors)."""
    heading_source: Literal["yaw", "velocity"] = "yaw"
    """The steering reference: the pose's yaw, or the velocity vector as the original (noisy at low speed)."""
    speed_gain: float = 8.0
    """1/s: speed = gain x distance to the target before clamping (the original's 8)."""
    min_speed: float = 0.2
    """m/s: the lowest speed while tracking (the original's 0.2)."""
    max_speed: float = 0.7
    """m/s: the highest speed while tracking (the original: 1.0, the gait's top speed; 0.7 lets the
    trot make the course's bends inside its corridors)."""
    stop_distance: float = 0.01
    """m: closer to the target than this, stop (the original's 0.01)."""
    turn_base: float = 4.0
    """The original law's turn magnitude base (its 4)."""
    turn_offset: float = 1.3
    """The original law's turn factor (1.3 - |cos theta|) offset (its 1.3)."""
    slow_cos: float = 0.6
    """cos of the heading error: the original law slows to ``slow_speed`` and turns hard below it
    (the original's 0.8); the tuned law's speed falls to 0 at it (0.6: about 53 degrees)."""
    slow_speed: float = 0.1
    """m/s: the original law's speed when the target is well off the heading (its 0.1)."""
    hard_turn: float | None = 6.0
    """The original law's least turn magnitude when off the heading: the gait's turn-on-the-spot
    rate (6); None: the formula alone."""
    amplitude: float = 1.0
    """The gait amplitude while tracking (1: nominal)."""
    min_velocity: float = 0.02
    """m/s: with ``heading_source="velocity"``, slower than this the yaw steers (the velocity's
    direction is noise when standing)."""
    turn_gain: float = 12.0
    """Turn command per rad of the tuned law's theta (the module docstring): with the waypoint 0.3-0.6
    m ahead that is 3.6-7.2 per rad of the true heading error near zero, and ``max_turn`` is reached
    from 61-42 degrees (it would be 0.5 rad, 29 degrees, were theta the angle itself, as intended
    when 12 was chosen; every measured lap since ran with this law, so it is kept and documented)."""
    max_turn: float = 6.0
    """The tuned law's largest turn command: the gait's turn-on-the-spot rate (6)."""
    fixed_commands: dict[Mode, Command] = field(
        default_factory=lambda: dict(DEFAULT_FIXED_COMMANDS),
        metadata={TO_PLAIN: _fixed_commands_plain, FROM_PLAIN: merge_fixed_commands},
    )
    """The fixed modes' [speed, turn, amplitude]: the original's (report section 5), with SLOPE at
    0.6 m/s (``DEFAULT_FIXED_COMMANDS``). In JSON, mode name -> list; an override replaces the named modes only."""

    def __post_init__(self) -> None:
        law = renamed_value(self.law, "law", stacklevel=5)
        if law not in LAWS:
            raise ValueError(f"law must be 'original' or 'tuned', got {law!r}")
        object.__setattr__(self, "law", law)
        if self.heading_source not in ("yaw", "velocity"):
            raise ValueError(f"heading_source must be 'yaw' or 'velocity', got {self.heading_source!r}")


#: The original stack's controller (stack.md section 7): its law and fixed commands, steering by velocity.
ORIGINAL_CONTROLLER = ControllerConfig(
    law="original", heading_source="velocity", max_speed=1.0, slow_cos=0.8, fixed_commands=dict(ORIGINAL_FIXED_COMMANDS)
)


class Controller:
    """The original's point-tracking law plus its fixed modes (see the module docstring).

    ``config``: a :class:`ControllerConfig` (None: its defaults, the expert's); keyword arguments
    replace some of its fields (``Controller(ORIGINAL_CONTROLLER, hard_turn=None)``).
    """

    def __init__(self, config: ControllerConfig | None = None, **overrides: Any) -> None:
        config = config if config is not None else ControllerConfig()
        if overrides:
            config = replace(config, **overrides)
        self.config = config
        self.law = config.law
        self.turn_gain = float(config.turn_gain)
        self.max_turn = float(config.max_turn)
        self.heading_source = config.heading_source
        self.speed_gain = float(config.speed_gain)
        self.min_speed = float(config.min_speed)
        self.max_speed = float(config.max_speed)
        self.stop_distance = float(config.stop_distance)
        self.turn_base = float(config.turn_base)
        self.turn_offset = float(config.turn_offset)
        self.slow_cos = float(config.slow_cos)
        self.slow_speed = float(config.slow_speed)
        self.hard_turn = config.hard_turn
        self.amplitude = float(config.amplitude)
        self.min_velocity = float(config.min_velocity)
        self.fixed_commands = dict(config.fixed_commands)

    # --------------------------------------------------------------- the laws
    def speed_for(self, distance: float) -> float:
        """clamp(gain |d|, min, max); 0 when |d| < stop_distance."""
        if distance < self.stop_distance:
            return 0.0
        return float(min(max(self.speed_gain * distance, self.min_speed), self.max_speed))

    @staticmethod
    def distance_scaler(distance: float) -> float:
        """The original's scaler_distance2rot = min(4 d^2, 3) + 0.05 / (d^2 + 0.01)."""
        d2 = distance * distance
        return float(min(4.0 * d2, 3.0) + 0.05 / (d2 + 0.01))

    def heading_vector(
        self, yaw: float | None = None, velocity_xy: np.ndarray | tuple[float, float] | None = None
    ) -> np.ndarray | None:
        """The steering reference: the yaw's unit vector, or the velocity (yaw below ``min_velocity``)."""
        if self.heading_source == "velocity" and velocity_xy is not None:
            v = np.asarray(velocity_xy, dtype=float).reshape(2)
            if float(np.hypot(v[0], v[1])) >= self.min_velocity:
                return v
        if yaw is not None:
            return np.array([math.cos(yaw), math.sin(yaw)])
        if velocity_xy is not None:
            v = np.asarray(velocity_xy, dtype=float).reshape(2)
            if float(np.hypot(v[0], v[1])) > 0:
                return v
        return None

    def track(self, position_xy, target_xy, heading_xy) -> Command:
        """DEFAULT mode: drive towards ``target_xy`` given the heading vector ``heading_xy`` (world)."""
        p = np.asarray(position_xy, dtype=float).reshape(2)
        t = np.asarray(target_xy, dtype=float).reshape(2)
        d = t - p
        dist = float(np.hypot(d[0], d[1]))
        if dist < self.stop_distance:
            return Command(0.0, 0.0, self.amplitude)
        speed = self.speed_for(dist)
        if heading_xy is None:
            return Command(speed, 0.0, self.amplitude)
        v = np.asarray(heading_xy, dtype=float).reshape(2)
        vn = float(np.hypot(v[0], v[1]))
        if vn == 0.0:
            return Command(speed, 0.0, self.amplitude)
        cos_t = min(max(float(v @ d) / (vn * dist), -1.0), 1.0)
        cross = float(v[0] * d[1] - v[1] * d[0])
        if self.law == "tuned":
            return self._track_tuned(cos_t, cross, dist)
        direction = float(np.sign(cross))
        if direction == 0.0 and cos_t < 0.0:
            direction = 1.0  # straight behind: turn counter-clockwise
        magnitude = (self.turn_base + self.distance_scaler(dist)) * (self.turn_offset - abs(cos_t))
        if cos_t < self.slow_cos:
            speed = self.slow_speed
            if self.hard_turn is not None:
                magnitude = max(magnitude, float(self.hard_turn))
        return Command(speed, -direction * magnitude, self.amplitude)

    def _tuned_turn(self, theta: float) -> float:
        """The tuned law's turn for a heading error ``theta`` (rad, counter-clockwise positive):
        ``turn_gain`` per rad, clamped at ``max_turn`` (positive turn = clockwise)."""
        return min(max(-self.turn_gain * theta, -self.max_turn), self.max_turn)

    def _track_tuned(self, cos_t: float, cross: float, dist: float) -> Command:
        theta = math.atan2(cross, cos_t)  # from the heading to the target, counter-clockwise positive
        turn = self._tuned_turn(theta)
        gain = (cos_t - self.slow_cos) / (1.0 - self.slow_cos)
        speed = self.max_speed * min(max(gain, 0.0), 1.0) * min(1.0, self.speed_for(dist) / max(self.max_speed, 1e-9))
        if cos_t > 0.5:
            speed = max(speed, self.min_speed)
        else:
            speed = 0.0
        return Command(speed, turn, self.amplitude)

    def command(
        self,
        mode: Mode,
        position_xy: np.ndarray | tuple[float, float] | None = None,
        target_xy: np.ndarray | tuple[float, float] | None = None,
        yaw: float | None = None,
        velocity_xy: np.ndarray | tuple[float, float] | None = None,
    ) -> Command:
        """The command for a controller mode; DEFAULT needs position and target (and yaw or velocity)."""
        mode = Mode(mode)
        if mode is Mode.DEFAULT:
            if position_xy is None or target_xy is None:
                return self.fixed_commands[Mode.STOP]
            return self.track(position_xy, target_xy, self.heading_vector(yaw, velocity_xy))
        return self.fixed_commands[mode]

    def set_yaw_command(self, yaw: float, target_yaw: float) -> Command:
        """SET_YAW: turn on the spot towards ``target_yaw`` (rad). The original law turns at its fixed
        rate (turn 6), CW or CCW by the sign of the yaw error (target - yaw); the tuned law turns by
        ``turn_gain`` per rad of it, clamped at ``max_turn``, as its heading law does: a small error
        is turned out slowly, where a jolt of turn 6 leaves the trot spinning on past it."""
        error = wrap_angle(target_yaw - yaw)
        if self.law == "tuned":
            stop = self.fixed_commands[Mode.STOP]
            return Command(stop.speed, self._tuned_turn(error), stop.amplitude)
        return self.fixed_commands[turn_mode(error)]


__getattr__ = module_getattr(__name__, {"FIXED_COMMANDS": "ORIGINAL_FIXED_COMMANDS"}, globals())
