"""The control interface of the course's dog: the gait command, its limits and the control period.

One definition for the gait (:mod:`awesomedog_gym.gait`), the envs (Parkour-v0's action box,
Walk-v0's command), the expert's controller and the simulation harness
(:mod:`awesomedog_gym.gait_sim`).

The command is ``(speed, turn, amplitude)``, as in the course (course.md):

- ``speed`` in [-1, 1]: 1 asks for about 1 m/s forward along the body x axis, negative walks backwards;
- ``turn`` in [-6, 6]: positive turns CLOCKWISE (negative yaw rate); +-4 nominal, +-6 turns on the spot;
- ``amplitude`` in [0.5, 1.6]: 1 nominal; raised it lifts the feet higher (1.2 for a slope,
  1.4 to climb). 1.6 is the top of the scripted trot's documented range: its swing apex rises
  linearly from 0.045 m at 1 to 0.11 m at 1.4 and is extrapolated up to 1.6 (0.14 m, half the
  leg's 0.28 m length), where it stops. The gait clips every command to these ranges, and
  Parkour-v0's action box is the same ranges, so every action the box admits is a command the
  gait carries out as sent (the box once reached amplitude 2.0, which the gait clipped to 1.6).

Timing: the policy acts every ``CONTROL_DT`` = 0.02 s (50 Hz, the course's gait loop), which
is ``FRAME_SKIP`` = 10 physics steps of ``PHYSICS_TIMESTEP`` = 0.002 s (robot.xml's
``<option timestep>``). The envs take ``frame_skip`` and ``timestep`` keywords with these as
defaults; a gait's clock advances by ``CONTROL_DT`` per call.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

PHYSICS_TIMESTEP = 0.002  # s, robot.xml's <option timestep>
FRAME_SKIP = 10  # physics steps per control step
CONTROL_DT = 0.02  # s, FRAME_SKIP * PHYSICS_TIMESTEP: the 50 Hz control period

COMMAND_FIELDS = ("speed", "turn", "amplitude")
SPEED_RANGE = (-1.0, 1.0)  # ~m/s
TURN_RANGE = (-6.0, 6.0)  # positive clockwise; yaw rate asked for -0.2 rad/s per unit
AMPLITUDE_RANGE = (0.5, 1.6)  # 1 nominal
#: The neutral command: standing still at the nominal amplitude; also what a missing or
#: non-finite entry of a command becomes.
NEUTRAL_COMMAND = (0.0, 0.0, 1.0)
#: The action box of the command envs (Parkour-v0): exactly the gait's limits.
COMMAND_LOW = np.array([SPEED_RANGE[0], TURN_RANGE[0], AMPLITUDE_RANGE[0]], dtype=np.float32)
COMMAND_HIGH = np.array([SPEED_RANGE[1], TURN_RANGE[1], AMPLITUDE_RANGE[1]], dtype=np.float32)


@dataclass(frozen=True)
class Command:
    """A gait command: ``speed`` [-1, 1] (~m/s), ``turn`` (positive clockwise), ``amplitude`` (1 nominal)."""

    speed: float
    turn: float
    amplitude: float = 1.0

    def as_array(self) -> np.ndarray:
        """``[speed, turn, amplitude]`` as float64 (the action of a command env)."""
        return np.array([self.speed, self.turn, self.amplitude], dtype=float)


def clip_command_values(command) -> tuple[float, float, float]:
    """:func:`clip_command` as three Python floats (the gait's 50 Hz loop works on scalars)."""
    if type(command) is np.ndarray and command.shape == (3,) and command.dtype == np.float64:
        speed, turn, amplitude = command.tolist()  # an env's validated action: the common case, read directly
    else:
        speed, turn, amplitude = (np.asarray(command, dtype=float).reshape(-1)[:3].tolist() + [math.nan] * 3)[:3]
    # missing or non-finite entries take the neutral values
    speed = speed if math.isfinite(speed) else NEUTRAL_COMMAND[0]
    turn = turn if math.isfinite(turn) else NEUTRAL_COMMAND[1]
    amplitude = amplitude if math.isfinite(amplitude) else NEUTRAL_COMMAND[2]
    lo, hi = SPEED_RANGE
    speed = lo if speed < lo else (hi if speed > hi else speed)
    lo, hi = TURN_RANGE
    turn = lo if turn < lo else (hi if turn > hi else turn)
    lo, hi = AMPLITUDE_RANGE
    amplitude = lo if amplitude < lo else (hi if amplitude > hi else amplitude)
    return speed, turn, amplitude


def clip_command(command) -> np.ndarray:
    """(speed, turn, amplitude) clipped to the ranges above; NaN/inf -> the neutral values;
    a short command is padded with them."""
    return np.array(clip_command_values(command))


def slew_command(command: np.ndarray, last: np.ndarray, max_step: tuple[float, float]) -> np.ndarray:
    """``command`` ``(speed, turn, amplitude)`` with its speed and turn moved at most ``max_step``
    (speed, turn: the most each may change in one control step) from ``last``'s; the amplitude as asked
    (the gait changes step height at once: a climb's amplitude is a step, not a ramp)."""
    out = np.array(command, dtype=np.float64)
    for i, step in enumerate(max_step):
        out[i] = min(max(out[i], last[i] - step), last[i] + step)
    return out
