"""A small, deterministic simulation harness for gaits (used by the gait tests and for tuning).

``simulate(model, gait, commands, seconds, start_pose)`` spawns the dog at a pose with
its trunk at the standing height over the ground and the joints at ``DEFAULT_POSE``,
holds that pose for ``settle`` seconds, then runs the gait at 50 Hz (10 physics steps
of 0.002 s per control step, as the env does) and records the trunk trajectory. The spawn,
the checked physics step and the fall rule are the envs' (:mod:`awesomedog_gym.physics`).

``commands`` is either a fixed ``(speed, turn, amplitude)`` or a callable
``commands(t, state, pose) -> (3,)`` (t: seconds since the gait started, pose: trunk
(x, y, yaw) in the world), so a test can steer with a simple line follower.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import mujoco
import numpy as np

from awesomedog_gym.angles import wrap_angle
from awesomedog_gym.control import CONTROL_DT, FRAME_SKIP
from awesomedog_gym.height_scan import HeightScanner
from awesomedog_gym.physics import FALL_HEIGHT, DogPhysics, yaw_quat  # noqa: F401  (FALL_HEIGHT, yaw_quat re-exported)
from awesomedog_gym.robot import NOMINAL_HEIGHT, RobotState
from awesomedog_gym.track import Bounds, FinishLine, Pose2D, Track

#: What :func:`simulate` commands: one fixed ``(speed, turn, amplitude)``, or a schedule
#: ``commands(t, state, pose) -> (3,)``.
CommandSource = np.ndarray | tuple[float, float, float] | Callable[[float, RobotState, np.ndarray], np.ndarray]


def flat_track(half_size: float = 15.0) -> Track:
    """An empty track: a floor with no cones, boxes or ramps (for flat-ground gait tests)."""
    return Track(
        name="flat",
        cones=np.zeros((0, 3)),
        boxes=(),
        ramps=(),
        spawn=Pose2D(0.0, 0.0, 0.0),
        finish=FinishLine.northward(-1.0, 1.0, half_size - 1.0),
        bounds=Bounds(-half_size, half_size, -half_size, half_size),
        centerline=np.array([[0.0, 0.0], [0.0, half_size - 1.0]]),
        description="empty floor for gait tests",
    )


@dataclass
class SimResult:
    """Trajectory at the control rate (the first sample is the settled spawn)."""

    time: np.ndarray  # (N,) s since the gait started
    xyz: np.ndarray  # (N, 3) trunk position, world
    yaw: np.ndarray  # (N,) unwrapped, rad, CCW positive
    roll: np.ndarray  # (N,) rad
    pitch: np.ndarray  # (N,) rad, nose down positive
    height: np.ndarray  # (N,) trunk height over the ground below it, m
    fell: bool
    fall_time: float | None
    physics_error: bool = False  # the physics diverged (the run stopped there)

    def displacement_body(self) -> np.ndarray:
        """(forward, left) displacement in the frame of the initial heading, m."""
        d = self.xyz[-1, :2] - self.xyz[0, :2]
        c, s = math.cos(self.yaw[0]), math.sin(self.yaw[0])
        return np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1]])

    def mean_speed(self, skip: float = 2.0) -> float:
        """Mean forward speed along the initial heading after ``skip`` seconds, m/s."""
        i = int(np.searchsorted(self.time, skip))
        d = self.xyz[-1, :2] - self.xyz[i, :2]
        c, s = math.cos(self.yaw[0]), math.sin(self.yaw[0])
        return float((c * d[0] + s * d[1]) / max(self.time[-1] - self.time[i], 1e-9))

    def forward_speed(self, skip: float = 2.0) -> float:
        """Mean speed along the current heading (path speed, also right for curved paths) after ``skip`` s, m/s."""
        i = int(np.searchsorted(self.time, skip))
        d = np.diff(self.xyz[i:, :2], axis=0)
        yaw = 0.5 * (self.yaw[i:-1] + self.yaw[i + 1 :])
        along = d[:, 0] * np.cos(yaw) + d[:, 1] * np.sin(yaw)
        return float(along.sum() / max(self.time[-1] - self.time[i], 1e-9))

    def mean_yaw_rate(self, skip: float = 1.0) -> float:
        i = int(np.searchsorted(self.time, skip))
        return float((self.yaw[-1] - self.yaw[i]) / max(self.time[-1] - self.time[i], 1e-9))


def line_follower(
    point: tuple[float, float],
    heading: float,
    speed: float,
    amplitude: float = 1.0,
    gain: float = 2.0,
    turn_gain: float = 2.0,
    max_turn: float = 2.0,
) -> Callable[[float, RobotState, np.ndarray], np.ndarray]:
    """A command callable that walks along the line through ``point`` in direction ``heading`` (rad, world).

    ``speed`` < 0 walks the line backwards (the dog faces ``heading + pi``). The dog aims at
    ``atan(gain * cross-track error)`` back towards the line; turn = -turn_gain * heading error,
    clipped to +-max_turn (turn positive = clockwise).
    """
    d = np.array([math.cos(heading), math.sin(heading)])
    face = heading if speed >= 0 else heading + math.pi

    def command(t: float, state: RobotState, pose: np.ndarray) -> np.ndarray:
        e_left = d[0] * (pose[1] - point[1]) - d[1] * (pose[0] - point[0])  # + when left of the line
        desired = face - math.atan(gain * e_left)
        err = wrap_angle(desired - pose[2])
        return np.array([speed, float(np.clip(-turn_gain * err, -max_turn, max_turn)), amplitude])

    return command


def spawn(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    x: float,
    y: float,
    yaw: float,
    ground: float = 0.0,
    height: float = NOMINAL_HEIGHT,
) -> None:
    """:meth:`DogPhysics.spawn` on ``data``: reset it, trunk at (x, y, ground + height), heading ``yaw``, joints at DEFAULT_POSE."""
    DogPhysics(model, data).spawn(x, y, yaw, ground, height=height)


def euler_of_rotation(rot: np.ndarray) -> tuple[float, float, float]:
    """(roll, pitch nose-down positive, yaw) of a body->world rotation matrix."""
    yaw = math.atan2(rot[1, 0], rot[0, 0])
    pitch = -math.asin(max(-1.0, min(1.0, rot[2, 0])))  # body x pointing down -> positive
    roll = math.atan2(rot[2, 1], rot[2, 2])
    return roll, pitch, yaw


def simulate(
    model: mujoco.MjModel,
    gait,
    commands: CommandSource,
    seconds: float,
    start_pose: tuple[float, float, float] = (0.0, 0.0, 0.0),
    track: Track | None = None,
    settle: float = 0.5,
    stop_on_fall: bool = True,
    until: Callable[[np.ndarray], bool] | None = None,
) -> SimResult:
    """Run ``gait`` for ``seconds`` from ``start_pose`` = (x, y, yaw) and return the trajectory.

    ``track`` (optional) gives the ground height under the trunk (for spawning on a
    surface and for the fall check) and, for a gait with a ``height_scan_pattern``, the
    terrain its height scan reads; without it the ground is z = 0. ``until(xyz)``
    ends the run early when it returns True. A divergence of the physics ends the run
    (``physics_error``).
    """
    physics = DogPhysics(model)
    data, reader = physics.data, physics.reader
    ground_at = (lambda x, y: float(track.ground_height(x, y))) if track is not None else (lambda x, y: 0.0)
    pattern = getattr(gait, "height_scan_pattern", None)
    scanner = None
    if pattern is not None:
        scanner = HeightScanner(track.ground_height if track is not None else (lambda x, y: np.zeros(np.shape(x))), pattern)
    x0, y0, yaw0 = start_pose
    physics.spawn(x0, y0, yaw0, ground_at(x0, y0))
    n_settle = int(round(settle / CONTROL_DT))
    physics_error = False
    for _ in range(n_settle):
        if physics.step(FRAME_SKIP):
            physics_error = True
            break
    gait.reset()
    t0 = data.time
    n = int(round(seconds / CONTROL_DT))
    times, xyz, yaws, rolls, pitches, heights = [], [], [], [], [], []
    fell, fall_time = False, None
    yaw_prev, yaw_unwrapped = None, 0.0

    def record() -> RobotState:
        nonlocal yaw_prev, yaw_unwrapped
        g = ground_at(data.qpos[0], data.qpos[1])
        state = reader.read(data, g, scanner)
        roll, pitch, yaw = euler_of_rotation(reader.rotation(data))
        yaw_unwrapped = yaw if yaw_prev is None else yaw_unwrapped + (yaw - yaw_prev + math.pi) % (2 * math.pi) - math.pi
        yaw_prev = yaw
        times.append(data.time - t0)
        xyz.append(data.qpos[0:3].copy())
        yaws.append(yaw_unwrapped)
        rolls.append(roll)
        pitches.append(pitch)
        heights.append(state.height)
        return state

    state = record()
    for _ in range(0 if physics_error else n):
        if callable(commands):
            cmd = np.asarray(commands(data.time - t0, state, np.array([data.qpos[0], data.qpos[1], yaw_unwrapped])), dtype=float)
        else:
            cmd = np.asarray(commands, dtype=float)
        data.ctrl[:] = gait.targets(cmd, state)
        if physics.step(FRAME_SKIP):
            physics_error = True
            break
        state = record()
        if not fell and physics.fallen(state.height):
            fell, fall_time = True, times[-1]
            if stop_on_fall:
                break
        if until is not None and until(xyz[-1]):
            break
    return SimResult(
        np.array(times),
        np.array(xyz),
        np.array(yaws),
        np.array(rolls),
        np.array(pitches),
        np.array(heights),
        fell,
        fall_time,
        physics_error,
    )
