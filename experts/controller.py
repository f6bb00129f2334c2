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

The fixed modes send constant commands (``ORIGINAL_FIXED_COMMANDS``).

``law="tuned"`` (ours, measured on our dog's gait, whose yaw rate saturates near 0.9
rad/s at |turn| 6 and whose turning radius at full speed is over 1.5 m) replaces the
DEFAULT-mode law by a heading P-law that slows down in turns, so the dog does not run
wide into the cone walls at corners:

* theta = signed angle from the heading to the target (positive = target to the left);
* turn = clamp(-turn_gain * theta, -max_turn, max_turn);
* speed = max_speed * clamp((cos theta - slow_cos) / (1 - slow_cos), 0, 1), at least
  ``min_speed`` when the target is within 60 degrees of the heading, else 0 (turn on the spot).
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np

from awesomedog_gym.control import Command
from awesomedog_gym.experts.state_machine import Mode, turn_mode, wrap_angle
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


class Controller:
    """The original's point-tracking law plus its fixed modes (see the module docstring)."""

    def __init__(
        self,
        heading_source: Literal["yaw", "velocity"] = "yaw",
        speed_gain: float = 8.0,
        min_speed: float = 0.2,
        max_speed: float = 1.0,
        stop_distance: float = 0.01,
        turn_base: float = 4.0,
        turn_offset: float = 1.3,
        slow_cos: float = 0.8,
        slow_speed: float = 0.1,
        hard_turn: float | None = 6.0,
        amplitude: float = 1.0,
        min_velocity: float = 0.02,
        fixed_commands: dict[Mode, Command] | None = None,
        law: Literal["original", "tuned"] = "original",
        turn_gain: float = 8.0,
        max_turn: float = 6.0,
    ) -> None:
        law = renamed_value(law, "law")
        if law not in LAWS:
            raise ValueError(f"law must be 'original' or 'tuned', got {law!r}")
        self.law = law
        self.turn_gain = float(turn_gain)
        self.max_turn = float(max_turn)
        if heading_source not in ("yaw", "velocity"):
            raise ValueError(f"heading_source must be 'yaw' or 'velocity', got {heading_source!r}")
        self.heading_source = heading_source
        self.speed_gain = float(speed_gain)
        self.min_speed = float(min_speed)
        self.max_speed = float(max_speed)
        self.stop_distance = float(stop_distance)
        self.turn_base = float(turn_base)
        self.turn_offset = float(turn_offset)
        self.slow_cos = float(slow_cos)
        self.slow_speed = float(slow_speed)
        self.hard_turn = hard_turn
        self.amplitude = float(amplitude)
        self.min_velocity = float(min_velocity)
        self.fixed_commands = dict(ORIGINAL_FIXED_COMMANDS if fixed_commands is None else fixed_commands)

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
        cos_t = float(np.clip((v @ d) / (vn * dist), -1.0, 1.0))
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

    def _track_tuned(self, cos_t: float, cross: float, dist: float) -> Command:
        theta = math.atan2(cross, cos_t)  # from the heading to the target, counter-clockwise positive
        turn = float(np.clip(-self.turn_gain * theta, -self.max_turn, self.max_turn))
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
        """SET_YAW: turn on the spot, CW or CCW by the sign of the yaw error (target - yaw)."""
        return self.fixed_commands[turn_mode(wrap_angle(target_yaw - yaw))]


__getattr__ = module_getattr(__name__, {"FIXED_COMMANDS": "ORIGINAL_FIXED_COMMANDS"}, globals())
