"""The expert's control stage: the state machine's mode and the path -> one gait command.

In order: the waypoint on the path and the controller's law (or the mode's fixed command, steered
along the path while climbing forwards), the speed limits before bends and in narrow passages,
stuck recovery, and the slew limit on how fast the command may change. Commands are the gait's
``(speed, turn, amplitude)``: speed about m/s, turn positive clockwise, amplitude 1 nominal.
World frame: x east, y north, metres; yaw rad, CCW.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from awesomedog_gym.angles import wrap_angle
from awesomedog_gym.control import Command
from awesomedog_gym.experts.controller import Controller, ControllerConfig
from awesomedog_gym.experts.costmap import Costmap, passes_near_obstacle
from awesomedog_gym.experts.path_arc import arc_lengths
from awesomedog_gym.experts.state_machine import FsmOutput, Mode, State
from awesomedog_gym.experts.trajectory import select_waypoint
from awesomedog_gym.experts.typed_config import FROM_PLAIN

#: The controller modes that climb (fixed speed and raised amplitude).
CLIMB_MODES = (Mode.UPSTAIR, Mode.UPSTAIR_FORWARD, Mode.SLOPE)

#: The forward climbing modes, which ``ClimbSteeringConfig`` steers along the path.
FORWARD_CLIMB_MODES = (Mode.SLOPE, Mode.UPSTAIR_FORWARD)


@dataclass(frozen=True)
class WaypointConfig:
    """The target point on the path the law tracks."""

    ahead: tuple[float, float] = (0.3, 0.6)
    """(min, max) m ahead of the dog on the path (stack.md section 6: the original's 0.4..1.0 m). Nearer
    than the original: our trot's turning radius is over 1.5 m at full speed, and a far target cuts
    the corners of the course's 0.78 m corridors."""


@dataclass(frozen=True)
class ClimbSteeringConfig:
    """Steering in the forward climbing modes (SLOPE, UPSTAIR_FORWARD)."""

    enabled: bool = True
    """Keep the mode's speed and amplitude but steer along the path, instead of the original's fixed
    zero turn (the dog then walks off the side of a ramp it meets at an angle)."""
    max_turn: float = 6.0
    """The largest turn command while climbing: the gait's full turn rate (6, as in FOLLOW_PATH), so
    the law can hold the heading against the yaw a step gives the trunk while the hind feet are still
    below its edge (in the traced falls of docs/experiments/climb-margin the step turned a stalled
    climb round against a turn held at the old cap of 2).
    The original steered not at all (``enabled=False``); the limit is the gait's, not the course's."""


def _positive(value: object) -> bool:
    """Whether ``value`` is a finite number > 0 (a bool is not a number here)."""
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value) and value > 0


def _pair_or_none(current: object, value: object, where: str) -> object:
    """A plain ``[a, b]`` as a tuple of floats (other values as given: ``SpeedLimitConfig`` checks them)."""
    if isinstance(value, list):
        value = tuple(value)
    if isinstance(value, tuple) and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
        value = tuple(float(v) for v in value)
    return value


@dataclass(frozen=True)
class SpeedLimitConfig:
    """Speed limits along the path ahead."""

    corner_speed: tuple[float, float] | None = (0.2, 0.7)
    """(at a bend of ``corner_full_bend`` or more, straight) m/s: speed limits interpolated by the
    path's heading change over the next ``lookahead`` m; the straight limit is the law's top speed
    and the bend's the law's least (``ControllerConfig.min_speed``); None: off."""
    corner_full_bend: float = math.pi / 3
    """rad of heading change over ``lookahead`` at which the bend's limit applies in full (60 degrees:
    with 90 the trot still ran wide in the course's tightest corridor bends; see the expert-lap notes)."""
    lookahead: float = 1.0
    """m of path ahead (from its point nearest the dog) that the bend and narrow checks read: 1.4 s
    of walking at the law's 0.7 m/s, time for the slewed speed to come down before the bend."""
    braking: float | None = None
    """m/s^2: with a rate, the bend limit looks past the dog's window: each path point ahead starts a
    window of ``bend_window`` m whose bend gives a limit as ``corner_speed`` does, and the speed may
    exceed it by what braking at this rate takes off before that point, ``sqrt(limit^2 + 2 rate
    distance)``; the lowest over the points counts. None: the one window of ``lookahead`` m from the
    dog, whose limit holds however far in it the bend lies (the dog crawls towards a bend 1 m off).
    Off by default: at 0.5 and 1.0 m/s^2 the laps are 11-13% faster but fall more on hard courses
    (docs/experiments/bend-braking)."""
    bend_window: float = 0.5
    """m of path over which each point's bend is measured when ``braking`` is set: about the reach
    of the law's waypoint (``WaypointConfig.ahead``, 0.3-0.6 m), the stretch over which the law
    turns the dog through a bend at that point."""
    narrow_speed: tuple[float, float] | None = field(default=None, metadata={FROM_PLAIN: _pair_or_none})
    """(speed m/s, clearance m): the speed limit while the path over the next ``lookahead`` m passes
    within ``clearance`` of an obstacle cell of the last plan's costmap (read from its inflation
    costs): a slowdown for narrow passages whatever their bends. None: off."""

    def __post_init__(self) -> None:
        ns = self.narrow_speed
        if isinstance(ns, list):
            ns = tuple(ns)
            object.__setattr__(self, "narrow_speed", ns)
        if ns is not None and not (isinstance(ns, tuple) and len(ns) == 2 and all(_positive(v) for v in ns)):
            raise ValueError(f"narrow_speed must be (speed m/s, clearance m), both > 0, or None; got {ns!r}")
        if self.braking is not None and not _positive(self.braking):
            raise ValueError(f"braking must be a rate > 0 (m/s^2) or None; got {self.braking!r}")
        if not _positive(self.bend_window):
            raise ValueError(f"bend_window must be a length > 0 (m); got {self.bend_window!r}")


def path_window_arc(path: np.ndarray, x: float, y: float, lookahead: float) -> tuple[np.ndarray, np.ndarray]:
    """The path (K, 2) from its point nearest (x, y) over the next ``lookahead`` m, and each of its
    points' distance along the path from the first (K,), m."""
    rel = path - (x, y)
    start = int(np.argmin(np.einsum("ij,ij->i", rel, rel)))
    arc = arc_lengths(path, start)
    inside = arc <= lookahead
    return path[start:][inside], arc[inside]


def path_window(path: np.ndarray, x: float, y: float, lookahead: float) -> np.ndarray:
    """The path (K, 2) from its point nearest (x, y) over the next ``lookahead`` m."""
    return path_window_arc(path, x, y, lookahead)[0]


def unwrap_headings(headings: np.ndarray) -> np.ndarray:
    """A sequence of headings (rad) unwrapped, as ``np.unwrap(headings)`` computes it, with the same
    operations (this runs on every control step, where ``np.unwrap``'s generality costs more than
    its arithmetic)."""
    dd = headings[1:] - headings[:-1]
    ddmod = np.mod(dd + math.pi, 2 * math.pi) - math.pi
    np.copyto(ddmod, math.pi, where=(ddmod == -math.pi) & (dd > 0))
    correction = ddmod - dd
    np.copyto(correction, 0.0, where=np.abs(dd) < math.pi)
    return np.concatenate([headings[:1], headings[1:] + np.cumsum(correction)])


def heading_spread(headings: np.ndarray) -> float:
    """rad: the range (max - min) of a sequence of headings (rad) once unwrapped, as
    ``np.ptp(np.unwrap(headings))`` computes it."""
    unwrapped = unwrap_headings(headings)
    return float(unwrapped.max() - unwrapped.min())


def corner_speed_limit(config: SpeedLimitConfig, path: np.ndarray, x: float, y: float) -> float:
    """m/s: the bend limit from the path's heading change over the next ``lookahead`` m (1.0, the
    gait's top speed, with under 3 path points to measure a bend on)."""
    seg = path_window(path, x, y, config.lookahead)
    if len(seg) < 3:
        return 1.0
    d = np.diff(seg, axis=0)
    bend = heading_spread(np.arctan2(d[:, 1], d[:, 0]))
    lo, hi = config.corner_speed
    return float(hi - (hi - lo) * min(1.0, bend / config.corner_full_bend))


def braking_corner_limit(config: SpeedLimitConfig, path: np.ndarray, x: float, y: float) -> float:
    """m/s: the bend limit with braking (``config.braking`` set): each path point ahead of the dog's
    nearest one starts a window of ``bend_window`` m whose heading change gives a limit as
    :func:`corner_speed_limit`'s does; the speed may be ``sqrt(limit^2 + 2 braking s)`` for a point
    ``s`` m on; the lowest over the points within reach of the top speed (1.0, the gait's top speed,
    with under 3 path points ahead)."""
    lo, hi = config.corner_speed
    rate, window = float(config.braking), float(config.bend_window)
    reach = max(0.0, (hi * hi - lo * lo) / (2.0 * rate)) + window  # no bend farther on can limit
    seg, s = path_window_arc(path, x, y, reach)  # s: (M + 1,) m from the nearest point
    if len(seg) < 3:
        return 1.0
    d = np.diff(seg, axis=0)
    headings = unwrap_headings(np.arctan2(d[:, 1], d[:, 0]))  # (M,) of the segments
    start = np.arange(len(d))
    end = np.searchsorted(s, s[:-1] + window, side="right") - 1  # each window's last point
    width = max(1, int((end - start).max()))  # 0 where every segment is longer than the window
    j = start[:, None] + np.arange(width)[None, :]
    inside = j < end[:, None]  # the segments of each point's window
    j = np.minimum(j, len(d) - 1)
    spread = np.where(inside, headings[j], -np.inf).max(axis=1) - np.where(inside, headings[j], np.inf).min(axis=1)
    spread = np.where(end - start >= 2, spread, 0.0)  # a bend needs two segments
    limit = hi - (hi - lo) * np.minimum(1.0, spread / config.corner_full_bend)
    return float(np.sqrt(limit * limit + 2.0 * rate * s[:-1]).min())


def narrow_ahead(
    config: SpeedLimitConfig, path: np.ndarray, x: float, y: float, costmap: Costmap | None, cost_scaling_factor: float
) -> bool:
    """Whether the path ahead passes within ``narrow_speed[1]`` m of an obstacle cell of ``costmap``
    (built with ``cost_scaling_factor``; its inflation cost at that distance or more, unknown cells
    aside). False without a costmap."""
    if costmap is None:
        return False
    return passes_near_obstacle(costmap, path_window(path, x, y, config.lookahead), config.narrow_speed[1], cost_scaling_factor)


def speed_limit(
    config: SpeedLimitConfig, path: np.ndarray, x: float, y: float, costmap: Costmap | None, cost_scaling_factor: float
) -> float:
    """m/s: the lowest of the enabled limits at (x, y) on ``path`` (inf when none applies)."""
    if config.corner_speed is None:
        limit = math.inf
    elif config.braking is None:
        limit = corner_speed_limit(config, path, x, y)
    else:
        limit = braking_corner_limit(config, path, x, y)
    if config.narrow_speed is not None and narrow_ahead(config, path, x, y, costmap, cost_scaling_factor):
        limit = min(limit, config.narrow_speed[0])
    return limit


@dataclass(frozen=True)
class SlewConfig:
    """How fast the command may change."""

    rates: tuple[float, float] | None = (2.0, 15.0)
    """(speed per s, turn per s): the most the speed and turn commands may change (None: off). The
    trot pitches over when its turn flips sign within a few steps at speed; at 15/s a turn goes from
    one full turn (6) to the other in 0.8 s, and at 2/s the speed from the law's 0.7 m/s to 0 in 0.35 s."""
    climb_exit_brake: bool = False
    """Leaving a climbing mode, drop the speed at once to what the path law asks instead of at the
    slew rate (a climb's fixed 1.0 carries the dog on for a few tenths of a metre while slewing down)."""


class Slew:
    """The slew limit, remembering the last command sent (``last``)."""

    def __init__(self, config: SlewConfig, control_dt: float) -> None:
        self.config = config
        self.control_dt = control_dt
        self.reset()

    def reset(self) -> None:
        self.last = Command(0.0, 0.0, 1.0)

    def apply(self, command: Command, previous_mode: Mode) -> Command:
        """``command`` within the slew rates of ``last`` (which it becomes); with ``climb_exit_brake``
        the speed may fall freely when ``previous_mode`` (the last step's) climbed."""
        if self.config.rates is None:
            self.last = command
            return command
        ds, dt = (r * self.control_dt for r in self.config.rates)
        last = self.last
        brake = -math.inf if self.config.climb_exit_brake and previous_mode in CLIMB_MODES else -ds
        speed = last.speed + float(min(max(command.speed - last.speed, brake), ds))
        turn = last.turn + float(min(max(command.turn - last.turn, -dt), dt))
        self.last = Command(speed, turn, command.amplitude)
        return self.last


@dataclass(frozen=True)
class StuckRecoveryConfig:
    """Backing up when following the path does not move the dog (not in the original)."""

    stuck_time: float = 2.0
    """s of forward commands that moved the dog under ``min_progress`` before it backs up: at the
    law's least speed (0.2 m/s) 2 s of walking moves it 0.4 m, eight times ``min_progress``, so a dog
    that moved less is held (a leg caught on a cone). 0 turns the recovery off."""
    backup_time: float = 1.0
    """s of backing up: at ``backup_speed`` half a metre, out of a cone's or a riser's reach."""
    backup_speed: float = -0.5
    """m/s (negative: backwards) while backing up: half the gait's top speed."""
    min_progress: float = 0.05
    """m the dog must move within ``stuck_time``: a map cell, above the pose's jitter while standing."""
    forward_speed: float = 0.05
    """m/s: commands faster than this count as driving (slower ones only when they turn on the spot)."""
    spin_turn: float = 3.0
    """Turn commands of at least this magnitude at a speed of ``forward_speed`` or less count as
    turning on the spot: half the gait's full turn (6), a yaw rate of 0.6 rad/s asked for."""
    min_rotation: float = 0.2
    """rad of heading change that counts as progress, as ``min_progress`` m does: turning on the spot at
    ``spin_turn`` or more the trot turns 0.6 rad/s or faster (on flat ground, 1.2 rad in 2 s at turn 3,
    1.8 rad at 6), so a dog that turned less than a sixth of that in ``stuck_time`` is held (the trunk
    or a leg against a cone); well above the heading's sway of a few hundredths of a radian while the
    trot steps in place."""


class StuckRecovery:
    """Backs the dog up for ``backup_time`` s when it is held: commands that drive it (faster than
    ``forward_speed``) or turn it on the spot (``spin_turn`` or more) have for ``stuck_time`` s
    moved it under ``min_progress`` m and turned it under ``min_rotation`` rad (a leg caught on a
    cone, the trunk against one). Steps count control ticks of ``control_dt`` s; ``yaw`` in rad."""

    def __init__(self, config: StuckRecoveryConfig, control_dt: float) -> None:
        self.config = config
        self.control_dt = control_dt
        self.reset()

    def reset(self) -> None:
        self._anchor: tuple[float, float, float | None, int] = (0.0, 0.0, None, 0)  # pose and step of the last progress
        self._backup_left = 0

    def check(self, x: float, y: float, command: Command, step: int, yaw: float | None = None) -> tuple[Command, bool]:
        """The command for control step ``step`` at (x, y) heading ``yaw`` (None: no turning test:
        only driving counts) and whether a backup began on it."""
        c = self.config
        if self._backup_left > 0:
            self._backup_left -= 1
            return Command(c.backup_speed, 0.0, command.amplitude), False
        driving = command.speed > c.forward_speed
        spinning = yaw is not None and abs(command.turn) >= c.spin_turn
        if c.stuck_time <= 0 or not (driving or spinning):
            self._anchor = (x, y, yaw, step)
            return command, False
        ax, ay, ayaw, k = self._anchor
        if ayaw is None and yaw is not None:  # the first heading seen: turning is measured from it
            ayaw = yaw
            self._anchor = (ax, ay, yaw, k)
        turned = yaw is not None and abs(wrap_angle(yaw - ayaw)) > c.min_rotation
        if turned or math.hypot(x - ax, y - ay) > c.min_progress:
            self._anchor = (x, y, yaw, step)
        elif (step - k) * self.control_dt >= c.stuck_time:
            self._backup_left = int(c.backup_time / self.control_dt)
            self._anchor = (x, y, yaw, step + self._backup_left)
            return command, True
        return command, False


@dataclass(frozen=True)
class ControlConfig:
    """The control stage: law, waypoint, climb steering, speed limits, slew and stuck recovery."""

    controller: ControllerConfig = field(default_factory=ControllerConfig)
    waypoint: WaypointConfig = field(default_factory=WaypointConfig)
    climb_steering: ClimbSteeringConfig = field(default_factory=ClimbSteeringConfig)
    speed_limits: SpeedLimitConfig = field(default_factory=SpeedLimitConfig)
    slew: SlewConfig = field(default_factory=SlewConfig)
    stuck: StuckRecoveryConfig = field(default_factory=StuckRecoveryConfig)


@dataclass
class ControlStep:
    """One step's command, the target it tracked (None: none) and whether a stuck backup began."""

    command: Command
    target: np.ndarray | None = None
    backed_up: bool = False


class Control:
    """The state machine's output and the path -> the gait command, one control step at a time.

    ``control_dt``: s per control step; ``cost_scaling_factor``: the planning costmap's (the narrow
    check reads its inflation costs)."""

    def __init__(self, config: ControlConfig, control_dt: float, cost_scaling_factor: float) -> None:
        self.config = config
        self.control_dt = control_dt
        self.cost_scaling_factor = cost_scaling_factor
        self.controller = Controller(config.controller)
        self.slew = Slew(config.slew, control_dt)
        self.stuck = StuckRecovery(config.stuck, control_dt)
        self.reset()

    def reset(self) -> None:
        self.slew.reset()
        self.stuck.reset()
        self.last_mode = Mode.STOP  # the mode of the last step (the slew's climb exit brake reads it)

    def waypoint(self, path: np.ndarray, x: float, y: float, yaw: float, state: State) -> np.ndarray:
        """The target point (2,) world m on ``path`` for the dog at (x, y) facing ``yaw``."""
        lo, hi = self.config.waypoint.ahead
        return select_waypoint(path, (x, y), (math.cos(yaw), math.sin(yaw)), min_ahead=lo, max_ahead=hi, state=state).xy

    def step(
        self,
        out: FsmOutput,
        x: float,
        y: float,
        yaw: float,
        velocity_xy: np.ndarray,
        path: np.ndarray | None,
        costmap: Costmap | None,
        step: int,
    ) -> ControlStep:
        """The command for the state machine's output ``out`` at pose (x, y, yaw), moving at
        ``velocity_xy`` (world m/s), with the plan's ``path`` (None: none) and ``costmap``."""
        c, ctl = self.config, self.controller
        target = None
        if out.state is State.SET_YAW:
            command = ctl.set_yaw_command(yaw, out.target_yaw)
        elif out.mode is Mode.DEFAULT:
            if out.target_xy is not None:
                target = out.target_xy
            elif path is not None:
                target = self.waypoint(path, x, y, yaw, out.state)
            command = ctl.command(Mode.DEFAULT, (x, y), target, yaw=yaw, velocity_xy=velocity_xy)
            if target is None:
                command = ctl.command(Mode.STOP)
            elif path is not None:
                limit = speed_limit(c.speed_limits, path, x, y, costmap, self.cost_scaling_factor)
                command = Command(min(command.speed, limit), command.turn, command.amplitude)
        else:
            command = ctl.command(out.mode)
            if c.climb_steering.enabled and out.mode in FORWARD_CLIMB_MODES and path is not None:
                target = self.waypoint(path, x, y, yaw, out.state)
                steer = ctl.command(Mode.DEFAULT, (x, y), target, yaw=yaw)
                turn = float(np.clip(steer.turn, -c.climb_steering.max_turn, c.climb_steering.max_turn))
                command = Command(command.speed, turn, command.amplitude)
        backed_up = False
        if out.mode is Mode.DEFAULT:
            command, backed_up = self.stuck.check(x, y, command, step, yaw)
        command = self.slew.apply(command, self.last_mode)
        self.last_mode = out.mode
        return ControlStep(command, target, backed_up)
