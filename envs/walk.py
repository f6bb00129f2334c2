"""``AwesomeDog/Walk-v0``: follow random gait commands on random terrain, for learning gaits.

## Description
The course's dog (course.md) on an open floor, optionally with steps or slopes, told to
follow a gait command ``(speed, turn, amplitude)`` that is re-drawn every few seconds.
It is the training ground for the learned and residual gaits of
:mod:`awesomedog_gym.train.gaits`, which plug in wherever the scripted gait
(:class:`awesomedog_gym.gait.ScriptedGait`) does. The dog spawns at the origin facing
north (+y, with a small random yaw); terrain runs along y (every box and ramp spans the
whole floor in x), so the ground under a point depends on its y only.

Terrain (``terrain``):
- ``"flat"``: the bare floor;
- ``"steps"``: platforms 0.6-1.6 m long in y on both sides of the spawn, whose heights
  change by 0.02 m to ``max_step_height`` (0.1 m) up or down from one to the next
  (heights kept within [0, 0.3] m);
- ``"slopes"``: humps of a ramp up, a plateau and a ramp down, ramps tilted 3° to
  ``max_slope_deg`` (10°), peaks up to 0.3 m;
- ``"mix"``: each pre-built variant is one of the three, cycling through ``mix_kinds``
  (default ``("flat", "steps", "slopes")``; repeat a kind to weight it).
``n_terrains`` variants (``terrain_seed`` fixes them) are compiled at construction;
each reset picks one at random.

## Commands
speed (1 = 1 m/s forward along the body x axis, negative backwards), turn (positive =
clockwise; yaw rate asked for ``-turn * yaw_rate_per_turn`` = -0.2 turn rad/s, as the
scripted gait reads it), amplitude (1 nominal; higher lifts the feet higher). Each
``command_interval`` seconds a new command is drawn uniformly from ``speed_range``
(-0.5, 1.0), ``turn_range`` (-4, 4), ``amplitude_range`` (1.0, 1.3); with probability
``p_zero_speed`` (0.1) the speed is 0 and with ``p_zero_turn`` (0.3) the turn is 0.
Commands come from a generator of their own seeded at reset, so an episode's command
schedule and terrain depend on the reset seed only, not on the mode or the policy.

## Action space
``Box(-1, 1, (8,), float32)`` in actuator order FL_hip, FL_knee, FR_hip, FR_knee, RL_hip,
RL_knee, RR_hip, RR_knee, then clipped to the joint ranges:
- default: joint targets as offsets from :data:`~awesomedog_gym.robot.DEFAULT_POSE`,
  ``target = DEFAULT_POSE + action_scale * action`` (0.6 rad per unit, as ParkourJoint-v0);
- ``residual=True``: ``target = gait_targets + residual_scale * action`` (0.15 rad per
  unit), ``gait_targets`` being the scripted gait's (``gait``, a ScriptedGait by default)
  targets for the same command and state. A zero action reproduces the scripted gait bit
  for bit.
Actions outside the box are clipped; NaN/inf or a wrong shape raise ``ValueError``.

## Observation space
A flat ``Box(-inf, inf, (N,), float32)``, laid out by :func:`observation_layout` (N = 38,
or 46 with ``residual=True``; 4 more with ``observe_foot_contact=True``, 18 more with
``observe_height_scan=True``, 1 more with ``observe_yaw_rate_cycle=True``), each field scaled to order 1:
``joint_pos - DEFAULT_POSE`` (8, rad) | ``0.1 * joint_vel`` (8, rad/s) | ``lin_vel`` (3,
body frame, m/s) | ``0.25 * ang_vel`` (3, body rad/s) | ``gravity`` (3, unit vector in the
body frame) | command ``(speed, turn / 6, amplitude - 1)`` (3) | phase clock ``(sin 2πφ,
cos 2πφ)`` (2; φ advances by ``dt / phase_period`` per step; ``phase_period`` defaults to
the scripted trot's period, so in residual mode φ is the phase the gait uses in the coming step) | previous action
(8) | residual only: ``gait_targets - DEFAULT_POSE`` (8, rad) | ``observe_foot_contact=True``
only: foot touch flags (4, 1.0 touching / 0.0 not, LEGS order FL FR RL RR; never noised),
for a blind policy to feel a step it did not see | ``observe_height_scan=True`` only:
``5 * clip(h, -1, 1)`` for the 18 readings ``h`` (m) of :mod:`awesomedog_gym.height_scan`
(trunk z - terrain z - 0.25 m at 0.1 m spacing from 0.3 m behind to 0.5 m ahead of the
trunk, under the left then the right legs, heading frame), for a policy that sees the
terrain coming | ``observe_yaw_rate_cycle=True`` only: ``0.25 *`` the mean body yaw rate read over
the last gait period (1, rad/s; the ``cycle_steps`` states read so far, this one included, until
one period has passed), the quantity the ``yaw_rate_*_cycle`` terms pay for, which a memoryless
policy cannot tell from one reading since the trot's yaw rate swings within every stride. :func:`build_observation`
builds it from a :class:`~awesomedog_gym.robot.RobotState`, so a gait can rebuild it
outside the env.

## Rewards
``reward = sum of the terms``, each in ``info`` as ``reward_<term>``:
- ``tracking_lin``: ``tracking_lin_weight * exp(-((v_x - v_cmd)² + tracking_lateral_factor * v_y²) / tracking_sigma_lin²)``
  (1.0, σ 0.25 m/s, factor 1.0; body-frame velocities, ``v_cmd = speed`` m/s): the command asks for no
  sideways speed, so by default the kernel pays for lateral sway as for a speed error; a trot
  that turns sways (the trunk is not the centre of its turn), and with a narrow σ that costs as
  much as missing the speed, so ``tracking_lateral_factor`` < 1 weighs the sway less (0: forward speed only);
- ``tracking_yaw``: ``tracking_yaw_weight * exp(-(ω_z - ω_cmd)² / tracking_sigma_yaw²)`` (0.5, σ 0.3 rad/s);
- ``orientation``: ``-orientation_weight * (g_x² + g_y²)`` (1.0; body-frame gravity tilt);
- ``action_rate``: ``-action_rate_weight * |a - a_prev|²`` (0.01);
- ``energy``: ``-energy_weight * Σ|τ q̇|`` (1e-3 per W);
- ``foot_slip``: ``-foot_slip_weight * Σ v_foot,xy²`` over feet in contact (0.1);
- ``foot_clearance``: ``-foot_clearance_weight * Σ max(0, foot_clearance_height - h_foot) * |v_foot,xy|``
  over feet in the air (0 by default; height 0.08 m), ``h_foot`` the sole's height over the
  terrain under it: a swinging foot that moves low is what trips on a riser;
- ``fall``: ``-fall_weight`` on the step the dog falls (2.0);
- ``speed_error``: ``-speed_error_weight * |v_x - v_cmd|`` (0 by default; the residual config sets 4.0):
  a linear penalty equal to the evaluated tracking error, which keeps a gradient where the
  exponential kernel is flat (large transients) and where it saturates (small surges within a stride);
- ``yaw_rate_error``: ``-yaw_rate_error_weight * |ω_z - ω_cmd|`` (0 by default);
- ``yaw_rate_error_cycle``: ``-yaw_rate_error_cycle_weight * |mean ω_z over the last gait period - ω_cmd|``
  (0 by default; the period is ``phase_period``, ``cycle_steps`` control steps, the mean over the steps since reset until one period
  has passed): the trot's yaw rate swings within every stride, so the instantaneous error is
  about as large for a gait that turns at the asked rate on average as for one that hardly
  turns; this term tells them apart (the heading an expert steers by integrates the mean).
- ``yaw_rate_shortfall_cycle``: ``-yaw_rate_shortfall_cycle_weight * max(0, |ω_cmd| - sign(ω_cmd) * mean ω_z)``
  over the same gait period (0 by default): only turning less than asked, in the asked direction,
  pays; walking straight (``ω_cmd = 0``) and turning faster than asked do not
  (:func:`yaw_rate_shortfall`).

## Episode end
``terminated`` on a fall (trunk lower than ``fall_height`` 0.12 m over the local ground,
or tilted more than 60°) or a physics error (``info["physics_error"]``). Truncation by
the registered ``max_episode_steps`` (1000 steps = 20 s).

## Info (every step)
``command`` (speed, turn, amplitude), ``speed_error`` ``|v_x - v_cmd|`` (m/s),
``yaw_rate_error`` ``|ω_z - ω_cmd|`` (rad/s), ``yaw_rate_error_cycle`` (rad/s, the term's error), ``v_x``, ``yaw_rate``, ``terrain`` (kind of
the variant), ``terrain_index``, ``fallen``, ``physics_error``, ``true_pose`` (x, y, z,
yaw), ``sim_time``, the ``reward_*`` terms, and for :func:`awesomedog_gym.metrics.run_episode`:
``finished`` (False), ``lap_time`` (sim s), ``cones_hit`` (0), ``progress`` (m walked
along the path).

## Domain randomisation (``domain_randomization``)
``True`` uses :data:`DR_DEFAULTS`; a dict overrides some of them; each reset draws
uniformly: ``friction`` (0.6, 1.25) × the sliding friction of the floor and terrain,
``mass`` (0.85, 1.15) × the trunk mass, ``kp`` (0.85, 1.15) × every actuator's position
gain, and ``sensor_noise`` (1.0) × Gaussian noise on what the policy (and in residual
mode the scripted gait) reads: σ = 0.01 rad joint positions, 0.2 rad/s joint velocities,
0.05 m/s body velocity, 0.05 rad/s body rates, 0.02 gravity direction, 0.01 m height
scan. Off by default.

## Keywords
``terrain``, ``observe_foot_contact`` (False), ``observe_height_scan`` (False), ``observe_yaw_rate_cycle`` (False), ``n_terrains`` (4), ``terrain_seed`` (0), ``max_step_height``,
``max_slope_deg``, ``residual``, ``action_scale``, ``residual_scale``, ``gait``,
``command_interval`` (4 s), ``speed_range``, ``turn_range``, ``amplitude_range``,
``p_zero_speed``, ``p_zero_turn``, ``yaw_rate_per_turn``, ``phase_period`` (s; default the gait's period),
``start_yaw_jitter`` (0.3 rad), ``reset_noise_scale`` (0.02 rad), ``domain_randomization``,
``frame_skip`` (10), ``timestep`` (0.002), the reward weights and sigmas above,
``foot_clearance_height``, ``fall_height``, ``render_mode``, ``width``/``height``/``camera_name`` (rendering).
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces
from gymnasium.envs.registration import register, registry

from awesomedog_gym.clipping import clip
from awesomedog_gym.errors import UsageError, check_number, check_pair
from awesomedog_gym.height_scan import HeightScanner, HeightScanPattern
from awesomedog_gym.rendering import RENDER_MODES, LazyRenderer, check_view
from awesomedog_gym.robot import DEFAULT_POSE, FOOT_RADIUS, JOINT_ACTION_SCALE, LEGS, N_JOINTS, NOMINAL_HEIGHT, RobotReader, RobotState
from awesomedog_gym.track import Bounds, Box, FinishLine, Pose2D, Ramp, Track
from awesomedog_gym.world import build_world

WALK_ENV_ID = "AwesomeDog/Walk-v0"
WALK_MAX_EPISODE_STEPS = 1000  # 20 s at 50 Hz
TERRAINS = ("flat", "steps", "slopes", "mix")
MIX_KINDS = ("flat", "steps", "slopes")  # the kinds "mix" cycles through by default
DEFAULT_ACTION_SCALE = JOINT_ACTION_SCALE  # rad per unit action (as ParkourJoint-v0)
DEFAULT_RESIDUAL_SCALE = 0.15  # rad per unit action on top of the scripted gait
DEFAULT_PHASE_PERIOD = 0.4  # s, fallback clock period (the scripted trot's period is used when there is one)
DEFAULT_YAW_RATE_PER_TURN = 0.2  # rad/s per unit of turn (the scripted gait's reading)
#: The command ranges episodes draw from (speed m/s, turn, amplitude), keyed by command field.
DEFAULT_COMMAND_RANGES: dict[str, tuple[float, float]] = {"speed": (-0.5, 1.0), "turn": (-4.0, 4.0), "amplitude": (1.0, 1.3)}
COMMAND_FIELDS = ("speed", "turn", "amplitude")
MAX_TILT_COS = math.cos(math.radians(60.0))
TURN_SCALE = 6.0

# Observation fields in order: (name, size, scale). "gait_targets" only in residual mode.
OBS_FIELDS: tuple[tuple[str, int, float], ...] = (
    ("joint_pos", N_JOINTS, 1.0),  # minus DEFAULT_POSE
    ("joint_vel", N_JOINTS, 0.1),
    ("lin_vel", 3, 1.0),
    ("ang_vel", 3, 0.25),
    ("gravity", 3, 1.0),
    ("command", 3, 1.0),  # speed, turn / 6, amplitude - 1
    ("phase", 2, 1.0),  # sin, cos
    ("prev_action", N_JOINTS, 1.0),
)
RESIDUAL_FIELD = ("gait_targets", N_JOINTS, 1.0)  # minus DEFAULT_POSE
CONTACT_FIELD = ("foot_contact", len(LEGS), 1.0)  # 1.0 where the foot touches, LEGS order
HEIGHT_SCAN_SCALE = 5.0  # per m of height-scan reading (a 0.1 m riser reads -0.5)
HEIGHT_SCAN_CLIP = 1.0  # m: readings are clipped to +-1 m before scaling
HEIGHT_SCAN_FIELD = ("height_scan", HeightScanPattern().size, HEIGHT_SCAN_SCALE)
YAW_RATE_CYCLE_FIELD = ("yaw_rate_cycle", 1, 0.25)  # mean body yaw rate over the last gait period, rad/s
#: The optional observation fields, keyed by the Walk-v0 keyword that appends each, in layout order
#: (the order of :func:`observation_layout`'s flags).
OPTIONAL_FIELDS: dict[str, tuple[str, int, float]] = {
    "observe_foot_contact": CONTACT_FIELD,
    "observe_height_scan": HEIGHT_SCAN_FIELD,
    "observe_yaw_rate_cycle": YAW_RATE_CYCLE_FIELD,
}

DR_DEFAULTS: dict[str, Any] = {
    "friction": (0.6, 1.25),
    "mass": (0.85, 1.15),
    "kp": (0.85, 1.15),
    "sensor_noise": 1.0,
}
_BADQPOS, _BADQVEL, _BADQACC = (int(w) for w in (mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL,
                                                   mujoco.mjtWarning.mjWARN_BADQACC))
NOISE_STD = {"joint_pos": 0.01, "joint_vel": 0.2, "lin_vel": 0.05, "ang_vel": 0.05, "gravity": 0.02, "height_scan": 0.01}


def observation_layout(residual: bool, foot_contact: bool = False, height_scan: bool = False,
                       yaw_rate_cycle: bool = False) -> list[tuple[str, int, float]]:
    """The observation's fields ``(name, size, scale)`` in order."""
    flags = (foot_contact, height_scan, yaw_rate_cycle)  # in OPTIONAL_FIELDS order
    return (list(OBS_FIELDS) + ([RESIDUAL_FIELD] if residual else [])
            + [field for field, on in zip(OPTIONAL_FIELDS.values(), flags) if on])


def observation_dim(residual: bool, foot_contact: bool = False, height_scan: bool = False, yaw_rate_cycle: bool = False) -> int:
    return sum(n for _, n, _ in observation_layout(residual, foot_contact, height_scan, yaw_rate_cycle))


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


def layout_has(layout: list, field: str) -> bool:
    """Whether a stored observation layout (list of ``[name, size, scale]``) has the field ``field``
    (``"foot_contact"``, ``"height_scan"``, ...)."""
    return any(f[0] == field for f in layout)


def observed_options(layout: list) -> dict[str, bool]:
    """Which optional fields a stored observation layout has, keyed by the Walk-v0 keyword that
    appends each (:data:`OPTIONAL_FIELDS` order, so ``observation_layout(residual, *options.values())``)."""
    return {keyword: layout_has(layout, field[0]) for keyword, field in OPTIONAL_FIELDS.items()}


def gait_period_steps(phase_period: float, dt: float) -> int:
    """Control steps of ``dt`` s in one gait period of ``phase_period`` s (at least 1)."""
    return max(1, int(round(phase_period / dt)))


def command_ranges(env_kwargs: dict[str, Any]) -> dict[str, tuple[float, float]]:
    """The (low, high) command ranges a Walk-v0 built with ``env_kwargs`` draws from, keyed by
    ``COMMAND_FIELDS`` (speed m/s, turn, amplitude): ``speed_range`` etc. where given, else the defaults."""
    return {name: tuple(float(v) for v in env_kwargs.get(f"{name}_range", DEFAULT_COMMAND_RANGES[name]))
            for name in COMMAND_FIELDS}


def default_phase_period(gait: Any = None) -> float:
    """The clock period: the gait's trot period (``gait.cfg.period``), else the scripted gait's default."""
    period = getattr(getattr(gait, "cfg", None), "period", None)
    if period is None:
        try:
            from awesomedog_gym.gait import ScriptedGaitConfig

            period = ScriptedGaitConfig().period
        except (ImportError, AttributeError):
            period = DEFAULT_PHASE_PERIOD
    return float(period)


def yaw_rate_shortfall(yaw_rate: float, asked: float) -> float:
    """How much slower than ``asked`` (rad/s) the dog turns in the asked direction: ``max(0, |asked| -
    sign(asked) * yaw_rate)``; 0 when nothing is asked or it turns at least as fast."""
    if asked == 0.0:
        return 0.0
    along = yaw_rate if asked > 0.0 else -yaw_rate  # the turn rate in the asked direction
    return max(0.0, abs(asked) - along)


def phase_features(phase: float) -> tuple[float, float]:
    return math.sin(2 * math.pi * phase), math.cos(2 * math.pi * phase)


def build_observation(state: RobotState, command: np.ndarray, phase: float, prev_action: np.ndarray,
                      gait_targets: np.ndarray | None = None, out: np.ndarray | None = None,
                      foot_contact: bool = False, height_scan: bool = False,
                      yaw_rate_cycle: float | None = None) -> np.ndarray:
    """The Walk-v0 observation (layout in the module docstring) of a state, command, phase and previous action.

    ``foot_contact``: append the four touch flags (``observe_foot_contact=True`` envs);
    ``height_scan``: then the state's height scan (``observe_height_scan=True`` envs);
    ``yaw_rate_cycle``: then this mean body yaw rate over the last gait period, rad/s
    (``observe_yaw_rate_cycle=True`` envs; None: no such field)."""
    n = observation_dim(gait_targets is not None, foot_contact, height_scan, yaw_rate_cycle is not None)
    if out is None:
        out = np.empty(n, dtype=np.float32)
    out[0:8] = state.joint_pos - DEFAULT_POSE
    out[8:16] = 0.1 * state.joint_vel
    out[16:19] = state.lin_vel
    out[19:22] = 0.25 * state.ang_vel
    out[22:25] = state.gravity
    out[25] = command[0]
    out[26] = command[1] / TURN_SCALE
    out[27] = command[2] - 1.0
    out[28], out[29] = phase_features(phase)
    out[30:38] = prev_action
    if gait_targets is not None:
        out[38:46] = gait_targets - DEFAULT_POSE
    k = observation_dim(gait_targets is not None)  # the optional fields follow the base ones
    if foot_contact:
        out[k : k + len(LEGS)] = state.foot_contact
        k += len(LEGS)
    if height_scan:
        scan = state.height_scan
        size = HEIGHT_SCAN_FIELD[1]
        if scan is None or np.shape(scan) != (size,):
            raise ValueError(f"the observation needs a height scan of {size} readings, but the state carries "
                             f"{'none' if scan is None else np.shape(scan)} (RobotState.height_scan is filled for a gait "
                             "whose height_scan_pattern is set)")
        out[k : k + size] = HEIGHT_SCAN_SCALE * clip(scan, -HEIGHT_SCAN_CLIP, HEIGHT_SCAN_CLIP)
        k += size
    if yaw_rate_cycle is not None:
        out[k] = YAW_RATE_CYCLE_FIELD[2] * yaw_rate_cycle
    return out


# ----------------------------------------------------------------------------- terrain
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


def make_terrain(kind: str, rng: np.random.Generator, max_step_height: float = 0.1, max_slope_deg: float = 10.0,
                 half_x: float = 16.0, y_lo: float = -16.0, y_hi: float = 28.0) -> tuple[Track, np.ndarray, np.ndarray]:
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
                ramps.append(Ramp(f"ramp{len(ramps)}", -half_x, half_x, s * y0, s * y1, 0.0, peak) if s > 0
                             else Ramp(f"ramp{len(ramps)}", -half_x, half_x, s * y1, s * y0, peak, 0.0))
                lo, hi = sorted((s * y1, s * y2))
                boxes.append(Box(f"plateau{len(boxes)}", -half_x, half_x, lo, hi, peak))
                ramps.append(Ramp(f"ramp{len(ramps)}", -half_x, half_x, s * y2, s * y3, peak, 0.0) if s > 0
                             else Ramp(f"ramp{len(ramps)}", -half_x, half_x, s * y3, s * y2, 0.0, peak))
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


class _Variant:
    """One compiled terrain: model, data, reader and the nominal values domain randomisation scales."""

    def __init__(self, kind: str, track: Track, ys: np.ndarray, zs: np.ndarray, timestep: float) -> None:
        self.kind = kind
        self.track = track
        self.ys, self.zs = ys, zs
        self.scanner = HeightScanner(lambda x, y: np.interp(y, ys, zs))  # the terrain depends on y only
        self.model, self.ids = build_world(track, timestep=timestep)
        self.data = mujoco.MjData(self.model)
        self.reader = RobotReader(self.model)
        m = self.model
        robot = set(self.ids.robot_geoms.tolist())
        self.terrain_geoms = np.array([g for g in range(m.ngeom) if g not in robot], dtype=np.int64)
        self.friction0 = m.geom_friction[self.terrain_geoms, 0].copy()
        self.mass0 = float(m.body_mass[self.ids.trunk_body])
        self.inertia0 = m.body_inertia[self.ids.trunk_body].copy()
        self.kp0 = m.actuator_gainprm[:, 0].copy()
        self.foot_sites = np.array([mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, f"{leg}_foot") for leg in LEGS])
        root = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "root")
        self.root_qpos = int(m.jnt_qposadr[root])
        self.root_dof = int(m.jnt_dofadr[root])
        self.ctrl_low, self.ctrl_high = m.actuator_ctrlrange.T.copy()
        self.warning_counts = self.data.warning.number  # a live view of MuJoCo's warning counters

    def ground(self, y: float) -> float:
        return float(np.interp(y, self.ys, self.zs))

    def randomise(self, friction: float, mass: float, kp: float) -> None:
        m = self.model
        m.geom_friction[self.terrain_geoms, 0] = self.friction0 * friction
        m.body_mass[self.ids.trunk_body] = self.mass0 * mass
        m.body_inertia[self.ids.trunk_body] = self.inertia0 * mass
        m.actuator_gainprm[:, 0] = self.kp0 * kp
        m.actuator_biasprm[:, 1] = -self.kp0 * kp


# ----------------------------------------------------------------------------- env
class WalkEnv(gym.Env):
    """Command tracking on random terrain (see the module docstring)."""

    metadata = {"render_modes": RENDER_MODES, "render_fps": 50}

    def __init__(
        self,
        terrain: str = "flat",
        residual: bool = False,
        render_mode: str | None = None,
        n_terrains: int = 4,
        terrain_seed: int = 0,
        mix_kinds: tuple[str, ...] = MIX_KINDS,
        max_step_height: float = 0.1,
        max_slope_deg: float = 10.0,
        action_scale: float = DEFAULT_ACTION_SCALE,
        residual_scale: float = DEFAULT_RESIDUAL_SCALE,
        gait: Any = None,
        command_interval: float = 4.0,
        speed_range: tuple[float, float] = DEFAULT_COMMAND_RANGES["speed"],
        turn_range: tuple[float, float] = DEFAULT_COMMAND_RANGES["turn"],
        amplitude_range: tuple[float, float] = DEFAULT_COMMAND_RANGES["amplitude"],
        p_zero_speed: float = 0.1,
        p_zero_turn: float = 0.3,
        yaw_rate_per_turn: float = DEFAULT_YAW_RATE_PER_TURN,
        phase_period: float | None = None,
        start_yaw_jitter: float = 0.3,
        reset_noise_scale: float = 0.02,
        domain_randomization: bool | dict[str, Any] = False,
        frame_skip: int = 10,
        timestep: float = 0.002,
        tracking_lin_weight: float = 1.0,
        tracking_yaw_weight: float = 0.5,
        tracking_sigma_lin: float = 0.25,
        tracking_sigma_yaw: float = 0.3,
        tracking_lateral_factor: float = 1.0,
        orientation_weight: float = 1.0,
        action_rate_weight: float = 0.01,
        energy_weight: float = 1e-3,
        foot_slip_weight: float = 0.1,
        foot_clearance_weight: float = 0.0,
        foot_clearance_height: float = 0.08,
        fall_weight: float = 2.0,
        speed_error_weight: float = 0.0,
        yaw_rate_error_weight: float = 0.0,
        yaw_rate_error_cycle_weight: float = 0.0,
        yaw_rate_shortfall_cycle_weight: float = 0.0,
        fall_height: float = 0.12,
        observe_foot_contact: bool = False,
        observe_height_scan: bool = False,
        observe_yaw_rate_cycle: bool = False,
        width: int = 640,
        height: int = 480,
        camera_name: str = "follow",
    ) -> None:
        if terrain not in TERRAINS:
            raise ValueError(f"terrain must be one of {', '.join(TERRAINS)}, got {terrain!r}")
        mix_kinds = tuple(mix_kinds)
        if not mix_kinds or any(k not in MIX_KINDS for k in mix_kinds):
            raise ValueError(f"mix_kinds must be a non-empty list of {', '.join(MIX_KINDS)}, got {list(mix_kinds)}")
        for name, value in (("n_terrains", n_terrains), ("frame_skip", frame_skip)):
            check_number(name, value, 1, integer=True)
        check_number("terrain_seed", terrain_seed, 0, integer=True)
        for name, value in (("action_scale", action_scale), ("residual_scale", residual_scale), ("command_interval", command_interval),
                            ("yaw_rate_per_turn", yaw_rate_per_turn), ("tracking_sigma_lin", tracking_sigma_lin),
                            ("tracking_sigma_yaw", tracking_sigma_yaw)) + ((("phase_period", phase_period),) if phase_period is not None else ()):
            check_number(name, value, 0, above=True)
        for name, value in (("p_zero_speed", p_zero_speed), ("p_zero_turn", p_zero_turn)):
            check_number(name, value, 0, maximum=1)
        check_number("fall_height", fall_height, 0)
        if gait is not None and not residual:
            raise ValueError("gait= is the base of the residual: pass residual=True with it")
        for name, pair in (("speed_range", speed_range), ("turn_range", turn_range), ("amplitude_range", amplitude_range)):
            lo, hi = check_pair(name, pair)
            if not lo <= hi:
                raise UsageError(f"{name} must be a finite (low, high) with low <= high, got {(lo, hi)}")
        check_number("max_step_height", max_step_height, 0, maximum=0.2)
        check_number("max_slope_deg", max_slope_deg, 0, maximum=20)
        for name, value in (("reset_noise_scale", reset_noise_scale), ("start_yaw_jitter", start_yaw_jitter)):
            check_number(name, value, 0)
        self.dr = self._parse_dr(domain_randomization)

        self.terrain = terrain
        self.residual = bool(residual)
        self.render_mode = render_mode
        self.frame_skip = int(frame_skip)
        rng = np.random.default_rng(terrain_seed)
        self.variants: list[_Variant] = []
        n = 1 if terrain == "flat" else int(n_terrains)
        for i in range(n):
            kind = terrain if terrain != "mix" else mix_kinds[i % len(mix_kinds)]
            track, ys, zs = make_terrain(kind, rng, max_step_height, max_slope_deg)
            self.variants.append(_Variant(kind, track, ys, zs, timestep))
        self._variant_index = 0
        self._v = self.variants[0]
        self.dt = self._v.model.opt.timestep * self.frame_skip
        self.metadata = {**self.metadata, "render_fps": int(round(1.0 / self.dt))}

        self.action_scale = float(action_scale)
        self.residual_scale = float(residual_scale)
        if self.residual and gait is None:
            from awesomedog_gym.gait import ScriptedGait

            gait = ScriptedGait()
        self.gait = gait if self.residual else None
        self.command_interval = float(command_interval)
        self.speed_range, self.turn_range, self.amplitude_range = tuple(speed_range), tuple(turn_range), tuple(amplitude_range)
        self.p_zero_speed, self.p_zero_turn = float(p_zero_speed), float(p_zero_turn)
        self.yaw_rate_per_turn = float(yaw_rate_per_turn)
        self.phase_period = float(phase_period) if phase_period is not None else default_phase_period(self.gait)
        self.cycle_steps = gait_period_steps(self.phase_period, self.dt)  # control steps in one gait period
        self._yaw_rate_cycle = PeriodMean(self.cycle_steps)  # of the true yaw rate, for the reward
        self._seen_yaw_rate_cycle = PeriodMean(self.cycle_steps)  # of the yaw rate the policy reads, for the observation
        self.start_yaw_jitter = float(start_yaw_jitter)
        self.reset_noise_scale = float(reset_noise_scale)
        self.w = dict(tracking_lin=tracking_lin_weight, tracking_yaw=tracking_yaw_weight, orientation=orientation_weight,
                      action_rate=action_rate_weight, energy=energy_weight, foot_slip=foot_slip_weight,
                      foot_clearance=foot_clearance_weight, fall=fall_weight,
                      speed_error=speed_error_weight, yaw_rate_error=yaw_rate_error_weight,
                      yaw_rate_error_cycle=yaw_rate_error_cycle_weight, yaw_rate_shortfall_cycle=yaw_rate_shortfall_cycle_weight)
        bad_weights = [k for k, val in self.w.items() if not (math.isfinite(val) and val >= 0)]
        if bad_weights:
            raise ValueError(f"reward weights must be finite and >= 0, got {', '.join(f'{k}={self.w[k]}' for k in bad_weights)}")
        self.sigma_lin, self.sigma_yaw = float(tracking_sigma_lin), float(tracking_sigma_yaw)
        if not (math.isfinite(tracking_lateral_factor) and tracking_lateral_factor >= 0):
            raise ValueError(f"tracking_lateral_factor must be a finite factor >= 0, got {tracking_lateral_factor}")
        self.tracking_lateral_factor = float(tracking_lateral_factor)
        self.fall_height = float(fall_height)
        if not (math.isfinite(foot_clearance_height) and foot_clearance_height >= 0):
            raise ValueError(f"foot_clearance_height must be a finite height >= 0 (m), got {foot_clearance_height}")
        self.foot_clearance_height = float(foot_clearance_height)
        self.width, self.height, self.camera_name = width, height, camera_name
        check_view(self._v.model, width, height, camera_name)
        self._render = LazyRenderer(render_mode, width, height, camera_name)

        self.action_space = spaces.Box(-1.0, 1.0, (N_JOINTS,), dtype=np.float32)
        self.observe_foot_contact = bool(observe_foot_contact)
        self.observe_height_scan = bool(observe_height_scan)
        self.height_scan_pattern = HeightScanPattern() if self.observe_height_scan else None
        self.observe_yaw_rate_cycle = bool(observe_yaw_rate_cycle)
        self.obs_dim = observation_dim(self.residual, self.observe_foot_contact, self.observe_height_scan,
                                       self.observe_yaw_rate_cycle)
        self.observation_space = spaces.Box(-np.inf, np.inf, (self.obs_dim,), dtype=np.float32)
        self._obs = np.zeros(self.obs_dim, dtype=np.float32)
        self.command = np.array([0.0, 0.0, 1.0])
        self._gait_targets = DEFAULT_POSE.copy()
        self._noise_scale = 0.0
        self._steps = 0

    # ------------------------------------------------------------------ helpers
    @staticmethod
    def _parse_dr(dr: bool | dict[str, Any]) -> dict[str, Any] | None:
        if dr is False or dr is None:
            return None
        if dr is True:
            return dict(DR_DEFAULTS)
        if not isinstance(dr, dict):
            raise ValueError(f"domain_randomization must be True, False or a dict, got {dr!r}")
        bad = set(dr) - set(DR_DEFAULTS)
        if bad:
            raise ValueError(f"unknown domain_randomization keys {sorted(bad)}; known: {sorted(DR_DEFAULTS)}")
        out = {**DR_DEFAULTS, **dr}
        for k in ("friction", "mass", "kp"):
            lo, hi = out[k]
            if not (0 < lo <= hi):
                raise ValueError(f"domain_randomization[{k!r}] must be (low, high) with 0 < low <= high, got {out[k]}")
        if not out["sensor_noise"] >= 0:
            raise ValueError(f"domain_randomization['sensor_noise'] must be >= 0, got {out['sensor_noise']}")
        return out

    @property
    def model(self) -> mujoco.MjModel:
        return self._v.model

    @property
    def data(self) -> mujoco.MjData:
        return self._v.data

    @property
    def track(self) -> Track:
        return self._v.track

    def ground_height(self, y: float) -> float:
        """Terrain height (m) at world y for the current variant."""
        return self._v.ground(y)

    def _sample_command(self) -> np.ndarray:
        r = self._cmd_rng
        speed = r.uniform(*self.speed_range)
        turn = r.uniform(*self.turn_range)
        amp = r.uniform(*self.amplitude_range)
        if r.random() < self.p_zero_speed:
            speed = 0.0
        if r.random() < self.p_zero_turn:
            turn = 0.0
        return np.array([speed, turn, amp])

    def _read_true_state(self) -> RobotState:
        """The robot's state from the data now (with the height scan where it is observed), no noise."""
        v = self._v
        ground = v.ground(float(v.data.qpos[v.root_qpos + 1]))
        return v.reader.read(v.data, ground, v.scanner if self.observe_height_scan else None)

    def _read_state(self, true_state: RobotState | None = None) -> RobotState:
        """The state the gait and the observation see: ``true_state`` (read now if not given) with the
        sensor noise of domain randomisation."""
        state = self._read_true_state() if true_state is None else true_state
        if self._noise_scale > 0:
            state = replace(state)  # noise goes on a copy: the true state is not changed
            r, s = self._noise_rng, self._noise_scale
            state.joint_pos = state.joint_pos + r.normal(0.0, s * NOISE_STD["joint_pos"], N_JOINTS)
            state.joint_vel = state.joint_vel + r.normal(0.0, s * NOISE_STD["joint_vel"], N_JOINTS)
            state.lin_vel = state.lin_vel + r.normal(0.0, s * NOISE_STD["lin_vel"], 3)
            state.ang_vel = state.ang_vel + r.normal(0.0, s * NOISE_STD["ang_vel"], 3)
            g = state.gravity + r.normal(0.0, s * NOISE_STD["gravity"], 3)
            state.gravity = g / np.linalg.norm(g)
            if state.height_scan is not None:
                state.height_scan = state.height_scan + r.normal(0.0, s * NOISE_STD["height_scan"], len(state.height_scan))
        return state

    def _phase(self) -> float:
        """Phase of the coming step (the scripted gait advances its clock before using it)."""
        return ((self._steps + 1) * self.dt / self.phase_period) % 1.0

    def _observation(self) -> np.ndarray:
        """The observation of ``self._state`` (called once per state read: it advances the period mean)."""
        if self.residual:
            self._gait_targets = np.asarray(self.gait.targets(self.command, self._state), dtype=float)
        seen_yaw_rate = (self._seen_yaw_rate_cycle.push(float(self._state.ang_vel[2])) if self.observe_yaw_rate_cycle
                         else None)
        build_observation(self._state, self.command, self._phase(), self._prev_action,
                          self._gait_targets if self.residual else None, self._obs, self.observe_foot_contact,
                          self.observe_height_scan, seen_yaw_rate)
        return self._obs.copy()

    def _validate(self, action: Any) -> np.ndarray:
        a = np.asarray(action, dtype=np.float64)
        if a.shape != self.action_space.shape:
            raise ValueError(f"action must have shape {self.action_space.shape}, got {a.shape}")
        if not np.isfinite(a).all():
            raise ValueError(f"action must be finite, got {a.tolist()}")
        return clip(a, -1.0, 1.0)

    # ------------------------------------------------------------------ gym API
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        rng = self.np_random
        # Every draw here is independent of the mode, so a seed gives the same terrain and commands.
        self._variant_index = int(rng.integers(len(self.variants)))
        self._v = v = self.variants[self._variant_index]
        self._cmd_rng = np.random.default_rng(int(rng.integers(2**63)))
        self._noise_rng = np.random.default_rng(int(rng.integers(2**63)))
        yaw = math.pi / 2 + rng.uniform(-self.start_yaw_jitter, self.start_yaw_jitter)
        joint_noise = rng.uniform(-self.reset_noise_scale, self.reset_noise_scale, N_JOINTS)
        dr = rng.uniform(0.0, 1.0, 3)
        if self.dr is not None:
            lo = np.array([self.dr[k][0] for k in ("friction", "mass", "kp")])
            hi = np.array([self.dr[k][1] for k in ("friction", "mass", "kp")])
            v.randomise(*(lo + dr * (hi - lo)))
            self._noise_scale = float(self.dr["sensor_noise"])
        else:
            v.randomise(1.0, 1.0, 1.0)
            self._noise_scale = 0.0

        m, d = v.model, v.data
        mujoco.mj_resetData(m, d)
        r = v.root_qpos
        d.qpos[r : r + 3] = (0.0, 0.0, NOMINAL_HEIGHT + v.ground(0.0))
        d.qpos[r + 3 : r + 7] = (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))
        d.qpos[v.reader.qpos_adr] = DEFAULT_POSE + joint_noise
        d.ctrl[:] = DEFAULT_POSE
        mujoco.mj_forward(m, d)
        if self.gait is not None:
            self.gait.reset()

        self._steps = 0
        self._fallen = False
        self._path = 0.0
        self._prev_xy = d.qpos[r : r + 2].copy()
        self._prev_action = np.zeros(N_JOINTS, dtype=np.float32)
        self._prev_feet = d.site_xpos[v.foot_sites, :2].copy()
        self._yaw_rate_cycle.reset()
        self._seen_yaw_rate_cycle.reset()
        self.command = self._sample_command()
        self._next_command_time = self.command_interval
        self._state = self._read_state()
        obs = self._observation()
        info = self._info(physics_error=False)
        if self.render_mode == "human":
            self.render()
        return obs, info

    def step(self, action: Any):
        a = self._validate(action)
        v = self._v
        m, d = v.model, v.data
        if self.residual:
            targets = self._gait_targets + self.residual_scale * a
        else:
            targets = DEFAULT_POSE + self.action_scale * a
        d.ctrl[:] = clip(targets, v.ctrl_low, v.ctrl_high)
        command = self.command
        physics_error = self._physics(self.frame_skip)
        self._steps += 1

        r, r_dof = v.root_qpos, v.root_dof
        rot = d.xmat[v.ids.trunk_body].reshape(3, 3)
        lin_vel = rot.T @ d.qvel[r_dof : r_dof + 3]
        yaw_rate = float(d.qvel[r_dof + 5])  # free-joint angular velocity is in the body frame
        v_cmd = float(command[0])
        w_cmd = -float(command[1]) * self.yaw_rate_per_turn
        ev = float(lin_vel[0]) - v_cmd
        ew = yaw_rate - w_cmd
        yaw_rate_cycle = self._yaw_rate_cycle.push(yaw_rate)  # mean over the last period (the steps since reset until one)
        ew_cycle = yaw_rate_cycle - w_cmd
        xy = d.qpos[r : r + 2].copy()
        dxy = xy - self._prev_xy
        self._path += math.sqrt(float(dxy.dot(dxy)))  # np.linalg.norm's value without its overhead
        self._prev_xy = xy

        feet = d.site_xpos[v.foot_sites]
        foot_vel = (feet[:, :2] - self._prev_feet) / self.dt
        self._prev_feet = feet[:, :2].copy()
        true_state = self._read_true_state()
        foot_speed2 = (foot_vel * foot_vel).sum(axis=1)
        slip = float((foot_speed2 * true_state.foot_contact).sum())
        deficit = 0.0
        if self.w["foot_clearance"] > 0:  # off by default: keep the 50 Hz step free of it
            clearance = feet[:, 2] - FOOT_RADIUS - np.interp(feet[:, 1], v.ys, v.zs)  # sole over the ground under it, m
            deficit = float(np.sum(np.maximum(self.foot_clearance_height - clearance, 0.0) * np.sqrt(foot_speed2)
                                   * ~true_state.foot_contact))
        power = float(np.abs(d.actuator_force * true_state.joint_vel).sum())
        up_z = rot[2, 2]
        fell = (not physics_error) and (true_state.height < self.fall_height or up_z < MAX_TILT_COS)
        self._fallen = self._fallen or fell

        w = self.w
        terms = {
            "tracking_lin": w["tracking_lin"] * math.exp(-(ev * ev + self.tracking_lateral_factor * float(lin_vel[1]) ** 2) / self.sigma_lin**2),
            "tracking_yaw": w["tracking_yaw"] * math.exp(-(ew * ew) / self.sigma_yaw**2),
            "orientation": -w["orientation"] * float(rot[2, 0] ** 2 + rot[2, 1] ** 2),
            "action_rate": -w["action_rate"] * float(np.square(a - self._prev_action).sum()),
            "energy": -w["energy"] * power,
            "foot_slip": -w["foot_slip"] * slip,
            "foot_clearance": -w["foot_clearance"] * deficit,
            "fall": -w["fall"] if fell else 0.0,
            "speed_error": -w["speed_error"] * abs(ev),
            "yaw_rate_error": -w["yaw_rate_error"] * abs(ew),
            "yaw_rate_error_cycle": -w["yaw_rate_error_cycle"] * abs(ew_cycle),
            "yaw_rate_shortfall_cycle": -w["yaw_rate_shortfall_cycle"] * yaw_rate_shortfall(yaw_rate_cycle, w_cmd),
        }
        if physics_error:
            terms = {k: 0.0 for k in terms}
        reward = float(sum(terms.values()))
        self._prev_action = a.astype(np.float32)

        # New command for the coming steps (the observation carries it).
        if d.time >= self._next_command_time - 1e-9:
            self.command = self._sample_command()
            self._next_command_time += self.command_interval
        self._state = self._read_state(true_state)
        terminated = bool(fell or physics_error)
        obs = self._observation()
        info = self._info(physics_error=physics_error)
        info.update({f"reward_{k}": val for k, val in terms.items()})
        info.update(command=np.asarray(command, dtype=float).copy(), speed_error=abs(ev), yaw_rate_error=abs(ew),
                    yaw_rate_error_cycle=abs(ew_cycle),
                    v_x=float(lin_vel[0]), yaw_rate=yaw_rate, next_command=self.command.copy())
        if self.render_mode == "human":
            self.render()
        return obs, reward, terminated, False, info

    # ------------------------------------------------------------------ internals
    def _physics(self, nstep: int) -> bool:
        """Advance the physics; True if it diverged (the state is then reset to keep obs finite)."""
        m, d = self._v.model, self._v.data
        before = self._divergence_warnings()
        mujoco.mj_step(m, d, nstep=nstep)
        bad = self._divergence_warnings() != before
        if bad or not (np.isfinite(d.qpos).all() and np.isfinite(d.qvel).all()):
            time = d.time
            mujoco.mj_resetData(m, d)
            d.time = time
            mujoco.mj_forward(m, d)
            return True
        return False

    def _divergence_warnings(self) -> int:
        """MuJoCo's count of bad-qpos, bad-qvel and bad-qacc warnings so far."""
        n = self._v.warning_counts
        return int(n[_BADQPOS] + n[_BADQVEL] + n[_BADQACC])

    def true_pose(self) -> np.ndarray:
        """(x, y, z, yaw) of the trunk, world frame."""
        v = self._v
        q = v.data.qpos[v.root_qpos : v.root_qpos + 7]
        w, x, y, z = q[3:7]
        return np.array([q[0], q[1], q[2], math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))])

    def _info(self, physics_error: bool) -> dict[str, Any]:
        t = float(self._v.data.time)
        return {
            "command": self.command.copy(),
            "terrain": self._v.kind,
            "terrain_index": self._variant_index,
            "fallen": self._fallen,
            "physics_error": physics_error,
            "true_pose": self.true_pose(),
            "sim_time": t,
            "finished": False,
            "lap_time": t,
            "cones_hit": 0,
            "progress": self._path,
        }

    # ------------------------------------------------------------------ rendering
    def render(self):
        return self._render.render(self.model, self.data)

    def close(self) -> None:
        self._render.close()


def register_walk() -> None:
    """Register ``AwesomeDog/Walk-v0`` if the package has not (importing this module does it)."""
    if WALK_ENV_ID not in registry:
        register(id=WALK_ENV_ID, entry_point="awesomedog_gym.envs.walk:WalkEnv", max_episode_steps=WALK_MAX_EPISODE_STEPS)


register_walk()
