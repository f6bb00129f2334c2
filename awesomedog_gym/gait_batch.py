"""The scripted trot of :class:`awesomedog_gym.gait.ScriptedGait` for N dogs at once, on numpy arrays.

:class:`ScriptedGaitBatch` holds N gaits' states as arrays (N,) and (N, 4) (legs in LEGS order)
and computes the joint targets of any subset of them in one pass, for a vector env
(:mod:`awesomedog_gym.envs.vector`). Each row is bit for bit what ``ScriptedGait.targets`` returns
for that dog (tests/test_gait_batch.py): the same operations in the same order, numpy's
elementwise ones giving the same IEEE results as Python's float arithmetic, the norms and
matrix products as numpy's (BLAS) per-row dot and matrix products, ``math.atan2`` where the
scalar gait uses it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from awesomedog_gym.control import AMPLITUDE_RANGE, NEUTRAL_COMMAND, SPEED_RANGE, TURN_RANGE
from awesomedog_gym.gait import (
    _KNEE_DENOM,
    _REACH,
    _SHANK2,
    _THIGH2,
    HIP_RANGE,
    INTEGRAL_LEAK,
    KNEE_RANGE,
    LEG_LENGTH,
    LEG_X,
    LEG_Y,
    REACH_FRACTION,
    ScriptedGaitConfig,
)
from awesomedog_gym.robot import FOOT_RADIUS, HIP_Y, SHANK_LENGTH, THIGH_LENGTH, RobotState

_PHASE_OFFSET = np.array([0.0, 0.5, 0.5, 0.0])  # diagonal pairs FL+RR and FR+RL
_LOW = np.array([SPEED_RANGE[0], TURN_RANGE[0], AMPLITUDE_RANGE[0]])
_HIGH = np.array([SPEED_RANGE[1], TURN_RANGE[1], AMPLITUDE_RANGE[1]])
_NEUTRAL = np.array(NEUTRAL_COMMAND)


def _clamp(x: np.ndarray, lo, hi) -> np.ndarray:
    """``clamp_scalar`` elementwise (lo <= hi): the same value, signed zeros included."""
    return np.minimum(np.maximum(x, lo), hi)


def _smoothstep(u: np.ndarray) -> np.ndarray:
    u = _clamp(u, 0.0, 1.0)
    return u * u * (3.0 - 2.0 * u)


class ScriptedGaitBatch:
    """``n`` scripted trots with one configuration (:class:`~awesomedog_gym.gait.ScriptedGaitConfig`)."""

    def __init__(self, n: int, config: ScriptedGaitConfig | None = None) -> None:
        self.n = int(n)
        self.cfg = c = config or ScriptedGaitConfig()
        self._swing_flat = np.array([float(v) for v in c.swing_flat])
        self._swing_delta = np.array([float(b) - float(a) for a, b in zip(c.swing_flat, c.swing_climb)])
        self._a_command = c.dt / (c.command_filter + c.dt)
        self._a_velocity = c.dt / (c.velocity_filter + c.dt)
        self._a_activity = c.dt / (c.activity_filter + c.dt)
        self._a_tilt = c.dt / (c.tilt_filter + c.dt)
        self.reset()

    def reset(self, i: int | None = None) -> None:
        """Reset gait ``i`` (None: all) to standing, as ``ScriptedGait.reset``."""
        if i is None:
            n = self.n
            self.phase = np.zeros(n)
            self.cmd = np.tile(np.array([0.0, 0.0, 1.0]), (n, 1))
            for name in ("v_meas", "w_meas", "speed_i", "yaw_i", "activity", "v_cmd", "w_cmd"):
                setattr(self, name, np.zeros(n))
            self.foot_x = np.zeros((n, 4))
            self.liftoff_x = np.zeros((n, 4))
            self.in_swing = np.zeros((n, 4), dtype=bool)
            self.tilt_slow = np.zeros((n, 3))
            self.found = np.zeros((n, 4), dtype=bool)
            self.search = np.zeros((n, 4))
            return
        for name in ("phase", "v_meas", "w_meas", "speed_i", "yaw_i", "activity", "v_cmd", "w_cmd"):
            getattr(self, name)[i] = 0.0
        self.cmd[i] = (0.0, 0.0, 1.0)
        for name in ("foot_x", "liftoff_x", "tilt_slow", "search"):
            getattr(self, name)[i] = 0.0
        self.in_swing[i] = False
        self.found[i] = False

    _STATE = ("phase", "cmd", "v_meas", "w_meas", "speed_i", "yaw_i", "activity", "v_cmd", "w_cmd")
    _LEG_STATE = ("foot_x", "liftoff_x", "in_swing", "tilt_slow", "found", "search")

    def targets(self, indices: Sequence[int], commands: np.ndarray, states: Sequence[RobotState]) -> np.ndarray:
        """(len(indices), 8) joint targets (rad, actuator order) of gaits ``indices`` for ``commands``
        (one (speed, turn, amplitude) row each) at ``states``; advances those gaits only."""
        idx = np.asarray(indices, dtype=np.int64)
        whole = idx.size == self.n and bool((idx == np.arange(self.n)).all())
        names = self._STATE + self._LEG_STATE
        s = {name: getattr(self, name) if whole else getattr(self, name)[idx] for name in names}
        out = self._targets(s, np.asarray(commands, dtype=float), states)
        if not whole:
            for name in names:
                getattr(self, name)[idx] = s[name]
        return out

    def _targets(self, s: dict[str, np.ndarray], command: np.ndarray, states: Sequence[RobotState]) -> np.ndarray:
        c = self.cfg
        dt = c.dt
        raw = _clamp(np.where(np.isfinite(command), command, _NEUTRAL), _LOW, _HIGH)
        cmd = s["cmd"]
        cmd[:] = cmd + self._a_command * (raw - cmd)
        speed, turn, amp = cmd[:, 0], cmd[:, 1], cmd[:, 2]
        climb = _clamp((amp - 1.0) / 0.4, 0.0, 1.5)
        k = np.minimum(climb, 1.0)

        lin_x = np.array([float(st.lin_vel[0]) for st in states])
        yaw_rate = np.array([float(st.ang_vel[2]) for st in states])
        a_vel = self._a_velocity
        s["v_meas"][:] = v_meas = s["v_meas"] + a_vel * (lin_x - s["v_meas"])
        s["w_meas"][:] = w_meas = s["w_meas"] + a_vel * (yaw_rate - s["w_meas"])

        # outer loops -> the body speed and yaw rate the foot pattern is computed for
        v_des = speed * c.max_speed * (1.0 - (1.0 - c.climb_speed_scale) * k)
        w_des = -turn * c.yaw_rate_per_turn
        commanded = (np.abs(raw[:, 0]) > 0.02) | (np.abs(raw[:, 1]) > 0.05)
        ev = v_des - v_meas
        ew = w_des - w_meas
        hold = 1.0 - k  # climbing: integrate less and leak as at a standstill (ScriptedGait.targets)
        leak = 1.0 - INTEGRAL_LEAK * k
        speed_i_on = _clamp(s["speed_i"] + hold * c.ki_speed * ev * dt, -c.speed_i_clamp, c.speed_i_clamp) * leak
        yaw_i_on = _clamp(s["yaw_i"] + hold * c.ki_yaw * ew * dt, -c.yaw_i_clamp, c.yaw_i_clamp) * leak
        v_cmd_on = v_des + c.kp_speed * ev + speed_i_on
        back = np.minimum(np.maximum(-v_des, 0.0) / 0.3, 1.0)
        w_max = c.max_yaw_cmd + back * (c.max_yaw_cmd_back - c.max_yaw_cmd)
        w_cmd_on = _clamp(w_des + c.kp_yaw * ew + yaw_i_on, -w_max, w_max)
        s["speed_i"][:] = np.where(commanded, speed_i_on, s["speed_i"] * (1.0 - INTEGRAL_LEAK))
        s["yaw_i"][:] = np.where(commanded, yaw_i_on, s["yaw_i"] * (1.0 - INTEGRAL_LEAK))
        v_cmd = np.where(commanded, v_cmd_on, 0.0)
        w_cmd = np.where(commanded, w_cmd_on, 0.0)
        dv = c.max_accel * dt
        s["v_cmd"][:] = v_cmd = _clamp(v_cmd, s["v_cmd"] - dv, s["v_cmd"] + dv)
        dw = c.max_yaw_accel * dt
        s["w_cmd"][:] = w_cmd = _clamp(w_cmd, s["w_cmd"] - dw, s["w_cmd"] + dw)
        moving = commanded | (np.abs(v_cmd) > 0.05) | (np.abs(w_cmd) > 0.1)
        s["activity"][:] = activity = s["activity"] + self._a_activity * (np.where(moving, 1.0, 0.0) - s["activity"])

        # stride per leg: the stance foot moves at -(v - w y); turning takes its share of the speed budget
        w_eff = c.turn_slip_gain * w_cmd
        v_max = np.maximum(c.max_leg_speed - np.abs(w_eff) * HIP_Y, 0.0)
        v_body = _clamp(v_cmd, -v_max, v_max)

        # phase clock
        s["phase"][:] = phase = (s["phase"] + dt / c.period) % 1.0
        duty = c.duty
        t_stance = duty * c.period
        x_lim = c.max_foot_x
        swing = self._swing_flat[None, :] + k[:, None] * self._swing_delta[None, :]
        lift_end, x0, x1, down, td = (swing[:, j, None] for j in range(5))
        apex = np.where(amp <= 1.0, c.step_height * amp, c.step_height + (c.climb_step_height - c.step_height) * climb)
        z_stand = -(c.height - FOOT_RADIUS)
        p = (phase[:, None] + _PHASE_OFFSET[None, :]) % 1.0
        stance = p < duty
        with np.errstate(divide="ignore", invalid="ignore"):
            sw = np.where(stance, 0.0, (p - duty) / (1.0 - duty))
            v_leg = v_body[:, None] - w_eff[:, None] * LEG_Y[None, :]
            foot_x, liftoff_x = s["foot_x"], s["liftoff_x"]
            fx_stance = _clamp(foot_x - v_leg * dt, -x_lim, x_lim)
            liftoff_x[:] = liftoff = np.where(~stance & ~s["in_swing"], foot_x, liftoff_x)
            x_td = _clamp(0.5 * v_leg * t_stance, -x_lim, x_lim)
            fx_swing = liftoff + (x_td - liftoff) * _smoothstep((sw - x0) / (x1 - x0))
            lift_swing = np.where(
                sw < lift_end,
                _smoothstep(sw / lift_end),
                np.where(sw > down, 1.0 - _smoothstep((sw - down) / (td - down)), 1.0),
            )
        fx = np.where(stance, fx_stance, fx_swing)
        lift = np.where(stance, 0.0, lift_swing)
        foot_x[:] = fx
        s["in_swing"][:] = ~stance
        feet_x = LEG_X[None, :] + fx
        feet_z = z_stand + lift * apex[:, None] * activity[:, None]

        # attitude: turn the pattern by level_gain of the trunk's roll/pitch back to the vertical
        tilt = self._tilt(np.array([st.gravity for st in states], dtype=float))
        slow = s["tilt_slow"]
        slow[:] = slow = slow + self._a_tilt * (tilt - slow)
        r0 = c.roll_gain * (tilt[:, 0] - slow[:, 0]) + c.roll_gain_slow * slow[:, 0]
        r1 = c.level_gain * (tilt[:, 1] - slow[:, 1]) + c.level_gain_slow * slow[:, 1]
        A = self._rotation(r0, r1)
        F = np.stack([feet_x, np.broadcast_to(LEG_Y, feet_x.shape), feet_z], axis=1)
        P = np.matmul(A, F)  # (N, 3, 4): feet from the trunk centre

        # search down, then keep the targets within reach
        contact = np.array([np.asarray(st.foot_contact, dtype=bool) for st in states])
        found = stance & (s["found"] | contact)
        s["found"][:] = found
        search = s["search"]
        search_max = (c.search_max * k)[:, None]
        searching = stance & ~found & (p > c.search_delay)
        search[:] = np.where(searching, np.minimum(search + c.search_rate * dt, search_max), np.where(stance, search, 0.0))
        out_x = P[:, 0, :] - LEG_X[None, :]
        z = P[:, 2, :] - search
        r_max2 = (REACH_FRACTION * LEG_LENGTH) ** 2
        out_z = np.maximum(z, -np.sqrt(np.maximum(r_max2 - out_x * out_x, 1e-6)))
        return _joints_from_feet(out_x, out_z)

    @staticmethod
    def _tilt(g: np.ndarray) -> np.ndarray:
        """(N, 3) :func:`~awesomedog_gym.gait.tilt_vector` of (N, 3) gravity directions."""
        n = np.sqrt(np.vecdot(g, g))
        g = g / np.where(n > 1e-9, n, 1e-9)[:, None]
        gx, gy, gz = g[:, 0], g[:, 1], g[:, 2]
        axis = np.stack([gy, -gx, np.zeros_like(gx)], axis=1)
        sn = np.sqrt(np.vecdot(axis, axis))
        angle = np.array([math.atan2(a, b) for a, b in zip(sn.tolist(), (-gz).tolist())])
        with np.errstate(divide="ignore", invalid="ignore"):
            tilt = np.stack([gy / sn * angle, -gx / sn * angle, 0.0 / sn * angle], axis=1)
        upright = sn < 1e-12
        if upright.any():
            tilt[upright] = np.where(gz[upright, None] < 0, 0.0, np.array([math.pi, 0.0, 0.0]))
        return tilt

    @staticmethod
    def _rotation(r0: np.ndarray, r1: np.ndarray) -> np.ndarray:
        """(N, 3, 3) :func:`~awesomedog_gym.gait.rotation_from_vector` of the vectors (r0, r1, 0)."""
        r = np.stack([r0, r1, np.zeros_like(r0)], axis=1)
        angle = np.sqrt(np.vecdot(r, r))
        with np.errstate(divide="ignore", invalid="ignore"):
            k0, k1, k2 = r0 / angle, r1 / angle, 0.0 / angle
        zero = np.zeros_like(k0)
        K = np.stack([zero, -k2, k1, k2, zero, -k0, -k1, k0, zero], axis=1).reshape(-1, 3, 3)
        A = np.eye(3) + np.sin(angle)[:, None, None] * K + (1.0 - np.cos(angle))[:, None, None] * np.matmul(K, K)
        still = angle < 1e-12
        if still.any():
            A[still] = np.eye(3)
        return A


def _joints_from_feet(x: np.ndarray, z: np.ndarray) -> np.ndarray:
    """(N, 8) :func:`~awesomedog_gym.gait.joints_from_feet` of (N, 4) foot positions relative to the hips."""
    r = np.hypot(x, z)
    scale = np.minimum(_REACH / np.where(r > 1e-9, r, 1e-9), 1.0)
    r = np.minimum(r, _REACH)
    xs, zs = x * scale, z * scale
    cos_knee = _clamp((r * r - _THIGH2 - _SHANK2) / _KNEE_DENOM, -1.0, 1.0)
    knee = -np.arccos(cos_knee)
    angles = np.arctan2(
        np.stack([-xs, SHANK_LENGTH * np.sin(-knee)]), np.stack([-zs, THIGH_LENGTH + SHANK_LENGTH * np.cos(knee)])
    )
    hip = angles[0] + angles[1]
    out = np.empty((x.shape[0], 8))
    out[:, 0::2] = _clamp(hip, -HIP_RANGE, HIP_RANGE)
    out[:, 1::2] = _clamp(knee, *KNEE_RANGE)
    return out
