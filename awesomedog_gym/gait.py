"""Scripted gaits: the command -> joint-target layer under every policy and expert.

Interface (fixed; :class:`Gait`)::

    gait.reset()
    targets = gait.targets(command, state)   # (8,) joint position targets, rad, actuator order

called at 50 Hz (``CONTROL_DT``); the env writes ``data.ctrl[:] = targets`` and steps the
physics 10 x 0.002 s. ``command = (speed, turn, amplitude)`` as in the course (course.md):

- ``speed`` in [-1, 1]: 1 asks for ``max_speed`` (1 m/s) forward, negative walks backwards;
- ``turn``: positive turns CLOCKWISE (negative yaw rate); +-4 nominal, +-6 the maximum
  (turning on the spot); the yaw rate asked for is ``-turn * yaw_rate_per_turn`` (0.2 rad/s
  per unit); measured on the spot: about 0.9-1.0 rad/s at +-6;
- ``amplitude``: 1 nominal; raised (1.2 slope, 1.4 climb) lifts the feet higher (apex 0.045 m
  at 1, 0.11 m at 1.4) with a lift-then-move swing and slows the walk (x0.5 at 1.4); below 1
  the apex shrinks.

Commands are sanitised by :func:`~awesomedog_gym.control.clip_command` (the limits of
:mod:`awesomedog_gym.control`, which Parkour-v0's action box shares): speed to [-1, 1], turn to
[-6, 6], amplitude to [0.5, 1.6]; NaN/inf entries become 0 (speed, turn) or 1 (amplitude); a short
command is padded with those values. A zero command (|speed| <= 0.02, |turn| <= 0.05)
brings the dog to a standstill with all feet down.

:class:`ScriptedGait` is a trot in Cartesian foot space (diagonal pairs FL+RR / FR+RL half a
period apart, period 0.4 s, duty 0.6, the trunk at :data:`TROT_HEIGHT`, 0.195 m): stance feet
sweep backwards at the body speed, swing feet lift, advance to the next touchdown point (half a
stance stride ahead) and come down.
Outer loops on the measured state: an integral speed loop on the body-frame forward
velocity (the open-loop stride already tracks within a few %; a proportional term made the
trot fall at 0.75-1 m/s), a yaw-rate PI on the gyro (its integral holds the heading at turn
0); both integrals learn a flat-ground bias, so while climbing (by the climb fraction, amplitude
1 -> 1.4) they stop learning and leak as at a standstill (docs/experiments/climb-integrals); and
attitude handling from the gravity direction (the foot pattern is turned back
towards the vertical by half the trunk's fast pitch and 0.35 of its slow part; roll: 0.5
and 0.25).
Turning, with no hip abduction, is a stride differential left vs right, overdriven x2
because the feet must slip sideways; turning takes its share of a per-foot speed budget
first. At raised amplitude a stance foot that finds no ground reaches down (stepping off).

:class:`SinusoidalGait` is the course's literal open-loop law (``offset + A sin(w t + phi)``
per joint, degrees) as a reference baseline; it barely moves our dog (about -0.02 m/s).

See ``awesomedog_gym/gait_sim.py`` for the simulation harness the tests use.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace
from typing import Protocol, runtime_checkable

import numpy as np

from awesomedog_gym.clipping import clamp_scalar as _clamp
from awesomedog_gym.clipping import clip
from awesomedog_gym.control import AMPLITUDE_RANGE, CONTROL_DT, SPEED_RANGE, TURN_RANGE, clip_command, clip_command_values  # noqa: F401  (re-exported)
from awesomedog_gym.course_gen import CLIMB_LIMIT  # the highest rise the gait climbs, m
from awesomedog_gym.robot import FOOT_RADIUS, HIP_X, HIP_Y, SHANK_LENGTH, THIGH_LENGTH, RobotState, leg_ik

# Leg geometry in LEGS order (FL, FR, RL, RR).
LEG_X = np.array([HIP_X, HIP_X, -HIP_X, -HIP_X])
LEG_Y = np.array([HIP_Y, -HIP_Y, HIP_Y, -HIP_Y])
_LEG_X = tuple(LEG_X.tolist())  # the same as Python floats, for the per-leg loop
_LEG_Y = tuple(LEG_Y.tolist())
#: Fraction of the speed and yaw integrals let go per control step at a standstill (a zero command:
#: down to about a third in 0.4 s), and, scaled by the climb fraction, while climbing (docs/experiments/climb-integrals).
INTEGRAL_LEAK = 0.05
_EYE3 = np.eye(3)
_EYE3.flags.writeable = False
LEG_LENGTH = THIGH_LENGTH + SHANK_LENGTH
#: The farthest a leg target reaches, hip to foot centre, as a fraction of LEG_LENGTH (the knee kept off its stop).
REACH_FRACTION = 0.98
#: The trot's trunk height, m (trunk centre over the ground under the stance feet): the highest at which
#: a hind stance foot still holds the lower ground while the trunk has risen by CLIMB_LIMIT onto a step,
#: REACH_FRACTION x LEG_LENGTH + FOOT_RADIUS - CLIMB_LIMIT = 0.2754 + 0.02 - 0.10 = 0.195 m. At the
#: standing pose's NOMINAL_HEIGHT (0.25 m) a leg has 0.045 m of reach left, and the expert's laps passed
#: 47% of the 0.09-0.10 m steps (90% at this height: docs/experiments/trot-height).
TROT_HEIGHT = round(REACH_FRACTION * LEG_LENGTH + FOOT_RADIUS - CLIMB_LIMIT, 3)
HIP_RANGE = 1.6  # joint and ctrl ranges of robot.xml
KNEE_RANGE = (-2.7, -0.1)


@runtime_checkable
class Gait(Protocol):
    def reset(self) -> None: ...

    def targets(self, command: np.ndarray, state: RobotState) -> np.ndarray: ...


def _norm(v: np.ndarray) -> float:
    """Euclidean norm of a 1-D vector, computed as ``np.linalg.norm`` does (sqrt of the dot product)."""
    return math.sqrt(float(v.dot(v)))


def _smoothstep_scalar(u: float) -> float:
    """3u^2 - 2u^3 on u clipped to [0, 1]."""
    u = _clamp(u, 0.0, 1.0)
    return u * u * (3.0 - 2.0 * u)


def joints_from_feet(x: np.ndarray, z: np.ndarray) -> np.ndarray:
    """(8,) joint targets, actuator order, from per-leg foot-centre positions relative to the hips.

    ``x`` forward, ``z`` up (body frame), metres, shape (4,) in LEGS order. Clipped to the joint ranges.
    """
    hip, knee = leg_ik(x, z)
    out = np.empty(8)
    out[0::2] = clip(hip, -HIP_RANGE, HIP_RANGE)
    out[1::2] = clip(knee, *KNEE_RANGE)
    return out


def tilt_vector(gravity: np.ndarray) -> np.ndarray:
    """Rotation vector (body frame, axis * angle) taking body-down (0, 0, -1) onto ``gravity``: the trunk's roll/pitch."""
    g = np.asarray(gravity, dtype=float)
    g = g / max(_norm(g), 1e-9)
    axis = np.array([g[1], -g[0], 0.0])  # (0, 0, -1) x g
    sn = _norm(axis)
    if sn < 1e-12:
        return np.zeros(3) if g[2] < 0 else np.array([math.pi, 0.0, 0.0])
    return axis / sn * math.atan2(sn, -g[2])


def rotation_from_vector(r: np.ndarray) -> np.ndarray:
    """Rotation matrix of a rotation vector (Rodrigues)."""
    r = np.asarray(r, dtype=float)
    angle = _norm(r)
    if angle < 1e-12:
        return np.eye(3)
    k = r / angle
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return _EYE3 + math.sin(angle) * K + (1.0 - math.cos(angle)) * (K @ K)


def partial_tilt(gravity: np.ndarray, fraction: float) -> np.ndarray:
    """Rotation matrix (body frame) by ``fraction`` of the rotation taking body-down (0, 0, -1) onto ``gravity``.

    Applied to foot positions expressed as if the trunk were level, it turns them by that
    fraction of the trunk's roll and pitch back towards the world vertical.
    """
    return rotation_from_vector(fraction * tilt_vector(gravity))


@dataclass
class ScriptedGaitConfig:
    """Parameters of :class:`ScriptedGait` (SI units: s, m, m/s, rad/s)."""

    # trot timing and posture
    period: float = 0.4  # trot cycle, s
    duty: float = 0.6  # stance fraction of the cycle (0.5 = no double support)
    height: float = TROT_HEIGHT  # trunk centre over the feet, m
    step_height: float = 0.045  # swing apex at amplitude 1, m (scaled down below amplitude 1)
    climb_step_height: float = 0.11  # swing apex at amplitude 1.4, m (linear from amplitude 1, extrapolated to 1.6)
    max_foot_x: float = 0.14  # |foot x| limit relative to the hip, m
    # swing timing as fractions of the swing: (lift end, advance start, advance end, descent start, touchdown);
    # interpolated from swing_flat at amplitude 1 to swing_climb at amplitude >= 1.4 (lift, then move)
    swing_flat: tuple[float, float, float, float, float] = (0.3, 0.15, 0.7, 0.65, 1.0)
    swing_climb: tuple[float, float, float, float, float] = (0.3, 0.25, 0.7, 0.6, 1.0)
    # command scaling
    max_speed: float = 1.0  # m/s asked for at speed 1
    climb_speed_scale: float = 0.5  # speed multiplier at amplitude >= 1.4 (shorter, careful strides)
    yaw_rate_per_turn: float = 0.2  # rad/s per unit of turn (turn 6 -> 1.2 rad/s)
    # speed loop (PI on the body-frame forward velocity)
    kp_speed: float = 0.0  # a proportional term made the trot pitch and fall at 0.75-1 m/s; the stride already tracks
    ki_speed: float = 0.5
    speed_i_clamp: float = 0.5  # m/s
    max_accel: float = 1.0  # rate limit of the commanded body speed, m/s^2
    # yaw loop (PI on the gyro yaw rate; the integral holds the heading). Both loops' integrals are
    # for the walk's steady bias (stride slip): at the climb fraction k they learn (1 - k) as fast and
    # leak by INTEGRAL_LEAK x k a step (the standstill's leak), since an obstacle's resistance is no bias
    kp_yaw: float = 1.0
    ki_yaw: float = 5.0
    yaw_i_clamp: float = 1.0  # rad/s
    max_yaw_accel: float = 3.0  # rate limit of that yaw rate, rad/s^2
    max_yaw_cmd: float = 1.5  # cap on the yaw rate the stride differential is computed for, rad/s
    max_yaw_cmd_back: float = 0.8  # the same while walking backwards (hard backward turns went unstable)
    turn_slip_gain: float = 2.0  # stride differential per unit of kinematic yaw: the feet must slip sideways to turn
    max_leg_speed: float = 1.3  # cap on a stance foot's speed; turning takes its share first, m/s
    # attitude: the foot pattern (feet relative to the trunk centre) is turned back towards the world
    # vertical by level_gain of the trunk's fast pitch (its deviation from a low-pass) and by
    # level_gain_slow of the slow pitch; roll likewise. Positive = the legs keep the feet under the hips
    # and yield to the tilt (high side longer), which trots far better than rigid legs; the smaller slow
    # share limits how much a step or a slope pitches the trunk (with 0.5 it pitched twice the terrain
    # angle). Negative (active levelling) was tried and fell much more often. The values were chosen on
    # stair/step/slope runs from 16 start offsets x 4 speeds and on flat command grids.
    level_gain: float = 0.5
    level_gain_slow: float = 0.35
    roll_gain: float = 0.5
    roll_gain_slow: float = 0.25
    tilt_filter: float = 0.4  # time constant separating fast and slow tilt, s
    # search down in stance for a foot without contact (after search_delay of the cycle); scaled by the climb
    # fraction (amplitude 1 -> off: on flat ground at speed it made the trot bounce)
    search_rate: float = 0.5  # m/s
    search_max: float = 0.07  # m
    search_delay: float = 0.1  # cycle fraction
    # filters
    velocity_filter: float = 0.15  # measured velocities, s
    command_filter: float = 0.1  # incoming command, s
    activity_filter: float = 0.15  # starting / stopping the foot lift, s
    dt: float = CONTROL_DT  # control period, s


class ScriptedGait:
    """Closed-loop Cartesian trot (see the module docstring).

    ``ScriptedGait(**overrides)`` or ``ScriptedGait(ScriptedGaitConfig(...), **overrides)``;
    the keywords are the fields of :class:`ScriptedGaitConfig`.
    """

    def __init__(self, config: ScriptedGaitConfig | None = None, **overrides) -> None:
        base = config or ScriptedGaitConfig()
        known = {f.name for f in fields(ScriptedGaitConfig)}
        bad = set(overrides) - known
        if bad:
            raise TypeError(f"unknown ScriptedGait parameters: {', '.join(sorted(bad))}")
        self.cfg = replace(base, **overrides)
        c = self.cfg
        if not (0.1 <= c.period <= 2.0 and 0.3 <= c.duty <= 0.9 and c.dt > 0):
            raise ValueError(f"implausible gait timing: period {c.period}, duty {c.duty}, dt {c.dt}")
        self._phase_offset = (0.0, 0.5, 0.5, 0.0)  # diagonal pairs FL+RR and FR+RL
        self._swing_flat = tuple(float(v) for v in c.swing_flat)
        self._swing_delta = tuple(float(b) - float(a) for a, b in zip(c.swing_flat, c.swing_climb))
        # the low-pass gains dt / (tau + dt) of the command, velocity, activity and tilt filters
        self._a_command = c.dt / (c.command_filter + c.dt)
        self._a_velocity = c.dt / (c.velocity_filter + c.dt)
        self._a_activity = c.dt / (c.activity_filter + c.dt)
        self._a_tilt = c.dt / (c.tilt_filter + c.dt)
        self.reset()

    def reset(self) -> None:
        # Per-leg state is kept in lists (LEGS order): the 50 Hz loop below works leg by leg on
        # Python floats, which for four legs is several times cheaper than numpy's per-call overhead.
        self.phase = 0.0
        self.cmd = (0.0, 0.0, 1.0)  # filtered command
        self.v_meas = 0.0
        self.w_meas = 0.0
        self.speed_i = 0.0
        self.yaw_i = 0.0
        self.activity = 0.0  # 0 standing .. 1 stepping
        self.v_cmd = 0.0  # body speed the strides are computed for, m/s
        self.w_cmd = 0.0  # yaw rate the stride differential is computed for, rad/s
        self.foot_x = [0.0] * 4  # foot x targets relative to the hips, m
        self.liftoff_x = [0.0] * 4
        self.in_swing = [False] * 4
        self._tilt_slow = (0.0, 0.0, 0.0)
        self.found = [False] * 4  # stance foot has touched the ground this stance
        self.search = [0.0] * 4  # search-down leg extension, m

    @staticmethod
    def _climb_fraction(amplitude: float) -> float:
        """0 at amplitude 1, 1 at 1.4 (climbing), up to 1.5."""
        return _clamp((amplitude - 1.0) / 0.4, 0.0, 1.5)

    def _aimed_speed(self, speed: float, k: float) -> float:
        c = self.cfg
        return speed * c.max_speed * (1.0 - (1.0 - c.climb_speed_scale) * k)

    def desired_speed(self, command) -> float:
        """Body-frame forward speed (m/s) the gait aims for at a steady ``command``: speed x
        ``max_speed``, slowed by the climb scaling at raised amplitude (before the outer loops)."""
        speed, _, amp = clip_command_values(command)
        return self._aimed_speed(speed, min(self._climb_fraction(amp), 1.0))

    def targets(self, command: np.ndarray, state: RobotState) -> np.ndarray:
        """(8,) joint targets (rad, actuator order) for ``command`` at ``state``.

        Written for speed on Python floats; the few operations whose rounding depends on
        how numpy computes them (the BLAS dot products and matrix products, ``hypot``,
        ``arccos``, ``arctan2``) are numpy's, so the targets are bit for bit those of the
        array formulation :class:`awesomedog_gym.gait_batch.ScriptedGaitBatch` (a test).
        """
        c = self.cfg
        dt = c.dt
        raw = clip_command_values(command)
        a_cmd = self._a_command
        s0, t0, m0 = self.cmd
        speed = s0 + a_cmd * (raw[0] - s0)
        turn = t0 + a_cmd * (raw[1] - t0)
        amp = m0 + a_cmd * (raw[2] - m0)
        self.cmd = (speed, turn, amp)
        climb = (amp - 1.0) / 0.4
        climb = 0.0 if climb < 0.0 else (1.5 if climb > 1.5 else climb)
        k = climb if climb < 1.0 else 1.0

        a_vel = self._a_velocity
        lin_x = float(state.lin_vel[0])
        yaw_rate = float(state.ang_vel[2])
        self.v_meas = self.v_meas + a_vel * (lin_x - self.v_meas)
        self.w_meas = self.w_meas + a_vel * (yaw_rate - self.w_meas)

        # outer loops -> the body speed and yaw rate the foot pattern is computed for
        v_des = speed * c.max_speed * (1.0 - (1.0 - c.climb_speed_scale) * k)
        w_des = -turn * c.yaw_rate_per_turn  # turn positive = clockwise = negative yaw rate
        commanded = abs(raw[0]) > 0.02 or abs(raw[1]) > 0.05
        if commanded:
            ev = v_des - self.v_meas
            ew = w_des - self.w_meas
            # climbing (k): the errors are the obstacle's resistance, not a bias to learn, and the
            # flat-ground bias learnt before does not hold on it: integrate less, leak as at a standstill
            hold = 1.0 - k
            leak = 1.0 - INTEGRAL_LEAK * k
            self.speed_i = _clamp(self.speed_i + hold * c.ki_speed * ev * dt, -c.speed_i_clamp, c.speed_i_clamp) * leak
            self.yaw_i = _clamp(self.yaw_i + hold * c.ki_yaw * ew * dt, -c.yaw_i_clamp, c.yaw_i_clamp) * leak
            v_cmd = v_des + c.kp_speed * ev + self.speed_i
            back = min(max(-v_des, 0.0) / 0.3, 1.0)  # 0 forwards .. 1 backwards at 0.3 m/s or more
            w_max = c.max_yaw_cmd + back * (c.max_yaw_cmd_back - c.max_yaw_cmd)
            w_cmd = _clamp(w_des + c.kp_yaw * ew + self.yaw_i, -w_max, w_max)
        else:
            self.speed_i *= 1.0 - INTEGRAL_LEAK
            self.yaw_i *= 1.0 - INTEGRAL_LEAK
            v_cmd = w_cmd = 0.0
        dv = c.max_accel * dt
        self.v_cmd = _clamp(v_cmd, self.v_cmd - dv, self.v_cmd + dv)
        dw = c.max_yaw_accel * dt
        self.w_cmd = _clamp(w_cmd, self.w_cmd - dw, self.w_cmd + dw)
        moving = commanded or abs(self.v_cmd) > 0.05 or abs(self.w_cmd) > 0.1
        self.activity = self.activity + self._a_activity * ((1.0 if moving else 0.0) - self.activity)

        # stride per leg: the stance foot moves at -(v - w y); turning takes its share of the speed budget
        w_eff = c.turn_slip_gain * self.w_cmd
        v_max = max(c.max_leg_speed - abs(w_eff) * HIP_Y, 0.0)
        v_body = _clamp(self.v_cmd, -v_max, v_max)

        # phase clock
        self.phase = (self.phase + dt / c.period) % 1.0
        duty = c.duty
        t_stance = duty * c.period
        x_lim = c.max_foot_x
        # swing timing at this amplitude: lift end, advance start/end, descent start, touchdown
        f, d = self._swing_flat, self._swing_delta
        lift_end, x0, x1, down, td = f[0] + k * d[0], f[1] + k * d[1], f[2] + k * d[2], f[3] + k * d[3], f[4] + k * d[4]
        if amp <= 1.0:
            apex = c.step_height * amp
        else:
            apex = c.step_height + (c.climb_step_height - c.step_height) * climb
        z_stand = -(c.height - FOOT_RADIUS)
        foot_x, liftoff_x, in_swing = self.foot_x, self.liftoff_x, self.in_swing
        phases, stances, feet_x, feet_z = [0.0] * 4, [False] * 4, [0.0] * 4, [0.0] * 4
        for leg in range(4):
            p = (self.phase + self._phase_offset[leg]) % 1.0
            stance = p < duty
            v_leg = v_body - w_eff * _LEG_Y[leg]
            # fore-aft: stance feet sweep back at the leg speed; swing feet go from liftoff to the next touchdown
            if stance:
                fx = _clamp(foot_x[leg] - v_leg * dt, -x_lim, x_lim)
                lift = 0.0
            else:
                s = (p - duty) / (1.0 - duty)  # swing progress 0..1
                if not in_swing[leg]:
                    liftoff_x[leg] = foot_x[leg]
                x_td = _clamp(0.5 * v_leg * t_stance, -x_lim, x_lim)
                liftoff = liftoff_x[leg]
                fx = liftoff + (x_td - liftoff) * _smoothstep_scalar((s - x0) / (x1 - x0))
                # vertical: lift over [0, lift_end], hold, lower over [down, td]
                if s < lift_end:
                    lift = _smoothstep_scalar(s / lift_end)
                elif s > down:
                    lift = 1.0 - _smoothstep_scalar((s - down) / (td - down))
                else:
                    lift = 1.0
            foot_x[leg] = fx
            in_swing[leg] = not stance
            phases[leg] = p
            stances[leg] = stance
            feet_x[leg] = _LEG_X[leg] + fx
            feet_z[leg] = z_stand + lift * apex * self.activity

        # attitude: turn the pattern by level_gain of the trunk's roll/pitch back to the vertical
        tx, ty, tz = _tilt_vector_floats(state.gravity)
        a_tilt = self._a_tilt
        sx, sy, sz = self._tilt_slow
        sx, sy, sz = sx + a_tilt * (tx - sx), sy + a_tilt * (ty - sy), sz + a_tilt * (tz - sz)
        self._tilt_slow = (sx, sy, sz)
        r0 = c.roll_gain * (tx - sx) + c.roll_gain_slow * sx
        r1 = c.level_gain * (ty - sy) + c.level_gain_slow * sy
        P = (_rotation_of_pitch_roll(r0, r1) @ np.array([feet_x, _LEG_Y, feet_z])).tolist()  # feet from the trunk centre

        # search down: a stance foot that has not found the ground extends its leg (stepping down);
        # then keep the targets within reach
        contact = state.foot_contact.tolist() if type(state.foot_contact) is np.ndarray else list(state.foot_contact)
        search_step = c.search_rate * dt
        search_max = c.search_max * k
        r_max2 = (REACH_FRACTION * LEG_LENGTH) ** 2
        found_list, search = self.found, self.search
        out_x, out_z = [0.0] * 4, [0.0] * 4
        for leg in range(4):
            stance = stances[leg]
            found = stance and (found_list[leg] or bool(contact[leg]))
            found_list[leg] = found
            if stance and not found and phases[leg] > c.search_delay:
                search[leg] = min(search[leg] + search_step, search_max)
            elif not stance:
                search[leg] = 0.0
            fx = P[0][leg] - _LEG_X[leg]
            z = P[2][leg] - search[leg]
            out_x[leg] = fx
            out_z[leg] = max(z, -math.sqrt(max(r_max2 - fx * fx, 1e-6)))
        return _joints_from_feet_lists(out_x, out_z)

    @property
    def tilt_slow(self) -> np.ndarray:
        """(3,) the low-passed trunk tilt (rotation vector, body frame, rad)."""
        return np.array(self._tilt_slow)


def _tilt_vector_floats(gravity: np.ndarray) -> tuple[float, float, float]:
    """:func:`tilt_vector` as three Python floats, bit for bit (the norms are numpy's BLAS dot products)."""
    g = np.asarray(gravity, dtype=float)
    n = math.sqrt(float(g.dot(g)))
    m = n if n > 1e-9 else 1e-9
    gx, gy, gz = g.tolist()
    gx, gy, gz = gx / m, gy / m, gz / m
    axis = np.array((gy, -gx, 0.0))  # (0, 0, -1) x g
    sn = math.sqrt(float(axis.dot(axis)))
    if sn < 1e-12:
        return (0.0, 0.0, 0.0) if gz < 0 else (math.pi, 0.0, 0.0)
    angle = math.atan2(sn, -gz)
    return gy / sn * angle, -gx / sn * angle, 0.0 / sn * angle


def _rotation_of_pitch_roll(r0: float, r1: float) -> np.ndarray:
    """:func:`rotation_from_vector` of ``(r0, r1, 0)``, bit for bit (its products are numpy's)."""
    r = np.array((r0, r1, 0.0))
    angle = math.sqrt(float(r.dot(r)))
    if angle < 1e-12:
        return np.eye(3)
    k0, k1, k2 = r0 / angle, r1 / angle, 0.0 / angle
    K = np.array(((0.0, -k2, k1), (k2, 0.0, -k0), (-k1, k0, 0.0)))
    return _EYE3 + math.sin(angle) * K + (1.0 - math.cos(angle)) * (K @ K)


_REACH = 0.999 * (THIGH_LENGTH + SHANK_LENGTH)
_KNEE_DENOM = 2 * THIGH_LENGTH * SHANK_LENGTH
_THIGH2, _SHANK2 = THIGH_LENGTH**2, SHANK_LENGTH**2


def _joints_from_feet_lists(x: list[float], z: list[float]) -> np.ndarray:
    """:func:`joints_from_feet` of four feet given as lists, bit for bit (:func:`~awesomedog_gym.robot.leg_ik`
    on Python floats, with numpy's ``hypot``, ``arccos`` and ``arctan2``, whose results differ from ``math``'s)."""
    r_list = np.hypot(x, z).tolist()
    xs, zs, cos_knee = [0.0] * 4, [0.0] * 4, [0.0] * 4
    for i in range(4):
        r = r_list[i]
        scale = _REACH / (r if r > 1e-9 else 1e-9)
        if scale > 1.0:
            scale = 1.0
        if r > _REACH:
            r = _REACH
        xs[i], zs[i] = x[i] * scale, z[i] * scale
        ck = (r * r - _THIGH2 - _SHANK2) / _KNEE_DENOM
        cos_knee[i] = -1.0 if ck < -1.0 else (1.0 if ck > 1.0 else ck)
    knee = (-np.arccos(cos_knee)).tolist()
    num, den = [0.0] * 8, [0.0] * 8
    for i in range(4):
        kn = knee[i]
        num[i], den[i] = -xs[i], -zs[i]
        num[4 + i], den[4 + i] = SHANK_LENGTH * math.sin(-kn), THIGH_LENGTH + SHANK_LENGTH * math.cos(kn)
    angles = np.arctan2(num, den).tolist()
    out = [0.0] * 8
    for i in range(4):
        hip = angles[i] + angles[4 + i]
        kn = knee[i]
        out[2 * i] = -HIP_RANGE if hip < -HIP_RANGE else (HIP_RANGE if hip > HIP_RANGE else hip)
        out[2 * i + 1] = KNEE_RANGE[0] if kn < KNEE_RANGE[0] else (KNEE_RANGE[1] if kn > KNEE_RANGE[1] else kn)
    return np.array(out)


# ---------------------------------------------------------------------------- the course's law
@dataclass
class SinusoidalGaitConfig:
    """The course's five gait parameters (degrees, rad/s) and how commands map onto them."""

    phase: float = 0.0  # P
    skew: float = 90.0  # S at turn 0
    skew_per_turn: float = 7.5  # S = skew - skew_per_turn * turn (turn 6 -> 45 deg, -6 -> 135 = -45 shifted by half a cycle)
    frequency: float = 7.0  # w, rad/s
    back_per_amplitude: float = 50.0  # Ab = back_per_amplitude * (amplitude - 1) (1.4 -> 20)


class SinusoidalGait:
    """The course's open-loop law ``offset + A sin(w t + phi)`` (course.md), on our joint conventions.

    Mapping: the course's thigh angle is our hip angle (positive = thigh back), its shank
    angle our knee angle (negative = bent), both in degrees; with these signs the
    offsets (thigh 15, shank -35) put the trunk at the course's spawn height 0.285 m.
    Command mapping (ours; the original's is unknown): |speed| (and |turn| / 4) scale the
    amplitudes; negative speed plays the law backwards in time; turn skews the phases
    (S = 90 - 7.5 turn); amplitude above 1 adds the back-leg change Ab. Open loop: ``state``
    is used only for the clock.
    """

    def __init__(self, config: SinusoidalGaitConfig | None = None, **overrides) -> None:
        cfg = config or SinusoidalGaitConfig()
        self.cfg = replace(cfg, **overrides)
        self.reset()

    def reset(self) -> None:
        self.t = 0.0

    def targets(self, command: np.ndarray, state: RobotState) -> np.ndarray:
        c = self.cfg
        speed, turn, amp = clip_command(command)
        direction = -1.0 if speed < 0 else 1.0
        self.t += direction * CONTROL_DT
        scale = _clamp(abs(speed) + abs(turn) / 4.0, 0.0, 1.0)
        P, S = c.phase, c.skew - c.skew_per_turn * turn
        Ac, Ab = 0.0, c.back_per_amplitude * max(amp - 1.0, 0.0)
        # LEGS order FL, FR, RL, RR
        phi = np.radians([-(P + S), -(P - S), P + S, P - S])
        back = np.array([0.0, 0.0, 1.0, 1.0])
        thigh_amp = 10.0 + Ac + Ab * back
        shank_amp = np.where(back > 0, -18.0 - Ac + Ab, -25.0 - Ac)
        thigh_off = 15.0 + 1.5 * Ac + Ab / 2 * back
        shank_off = -35.0 - 1.5 * Ac + Ab / 2 * back
        wave = np.sin(c.frequency * self.t + phi) * scale
        out = np.empty(8)
        out[0::2] = np.radians(thigh_off + thigh_amp * wave)
        out[1::2] = np.radians(shank_off + shank_amp * wave)
        out[1::2] = np.minimum(out[1::2], -0.1)  # knee range
        return out
