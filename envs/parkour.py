"""``AwesomeDog/Parkour-v0``: the course's dog runs the cone-lined parkour under gait commands.

## Description
The quadruped of the "Autonomous Quadruped" course (course.md) on the course track: a
start corridor, a diagonal dip, a northward corridor holding a 0.054 m step, a ±10°
slope hump and a two-tier stair, and a narrow final corridor to the finish line. 110
traffic cones line the track. The agent sends the course's gait command; a scripted
gait (:class:`awesomedog_gym.gait.ScriptedGait`) turns it into joint targets at 50 Hz.
``AwesomeDog/ParkourJoint-v0`` (``envs/parkour_joint.py``) is the same task with joint
targets as the action. Other courses: ``track="generated"`` draws a generated course
(:mod:`awesomedog_gym.course_gen`) at each reset, ``track="suite:<name>"`` runs a suite's
courses in order (:mod:`awesomedog_gym.suites`, :mod:`awesomedog_gym.course_pool`).

## Action space
``Box(low=[-1, -6, 0.5], high=[1, 6, 1.6], float32)``: ``(speed, turn, amplitude)``, the
gait command's limits (:mod:`awesomedog_gym.control`, which the gait clips to).
speed in [-1, 1] (1 is about 1 m/s, negative walks backwards), turn positive =
clockwise (about ±4 nominal, ±6 to turn on the spot), amplitude 1 nominal (raise it to
climb: 1.2 slope, 1.4 step). Actions outside the box are clipped; NaN/inf or a wrong shape raise ``ValueError``.
With ``command_slew=(speed per s, turn per s)`` the speed and turn the gait gets move at most that
fast from the last command (the expert's own slew limit is (2, 15): the trot pitches over when its
turn flips sign within a few steps at speed); off by default.

## Observation space
``Dict``:
- ``proprio``: float32, layout in :mod:`awesomedog_gym.observation` (joint positions and
  velocities, body velocity, body angular velocity, gravity in the body frame, foot
  contacts, height over ground, previous action).
- ``pose``: float32 ``(x, y, z, yaw)`` of the trunk in the world frame (x east, y north,
  z up, m; yaw rad, 0 along +x, counter-clockwise), as the original stack used. With
  ``odometry_noise > 0`` it drifts: per metre travelled the position error grows by
  ``odometry_noise`` metres along a slowly turning random direction, and with
  ``odometry_yaw_noise > 0`` the yaw error random-walks by that many rad per sqrt(metre);
  with ``odometry_z_noise > 0`` the height error grows by up to ``odometry_z_noise`` metres
  per metre travelled, its rate ``odometry_z_noise * cos(phase)`` with a slowly turning phase
  (the vertical twin of the position drift); all re-drawn at each reset.
- ``depth`` (unless ``depth=False``): float32 ``(H, W)`` z-depth in metres from the
  ray-cast camera on the head (:class:`awesomedog_gym.sensors.DepthCamera`); ``0.0``
  where nothing is hit within 10 m. Cast every ``depth_every`` control steps (the
  last image is repeated in between).
- ``scan`` (only with ``observe_scan=True``): float32 ``(252,)``, a privileged egocentric scan read
  from the track, no ray casting (:mod:`awesomedog_gym.envs.parkour_scan`): in the trunk's heading
  frame (x forward, y left, m), 121 terrain heights on an 11 x 11 grid (0.2 m cells, forward -0.4 to
  1.6 m, lateral -1 to 1 m; trunk z - terrain z - nominal height), then 121 cone cells on the
  same grid (1.0 where a cone centre lies in the cell), then the centre line's (x, y) at 0.5, 1,
  2, 3 and 4 m beyond the dog's ``progress`` (the route the expert knows). From the true pose.
- ``route`` (only with ``observe_route=True``): float32 ``(10,)``, the scan's last part alone: the
  centre line's (x, y) at 0.5, 1, 2, 3 and 4 m beyond ``progress``, in the heading frame of the
  *observed* pose (``pose``, odometry drift included): the route knowledge the expert has, for
  students that see the world only through the camera.

## Rewards
``progress_weight * Δs`` (metres gained along the track's centre line) ``-
cone_hit_weight`` per newly hit cone ``- fall_weight`` on a fall. Each term is in
``info`` as ``reward_progress``, ``reward_cones``, ``reward_fall``.

## Episode end
``terminated`` on a fall (trunk lower than ``fall_height`` over the *local* ground, or
tilted more than 60°: :func:`awesomedog_gym.physics.has_fallen`), at the finish line
(crossed in its direction, northwards on the course, with the progress along the centre
line within 1.5 m of the finish: a lap around the outside of the cones does not count), or
on a physics error (``info["physics_error"]``: :meth:`awesomedog_gym.physics.DogPhysics.step`).
Truncation by the registered ``max_episode_steps`` (9000 steps = 180 s of sim time).

## Info (at reset and every step)
``lap_time`` (sim s since reset, frozen once finished), ``finished``, ``cones_hit``,
``fallen``, ``progress`` (m along the centre line), ``distance_to_finish`` (m along the
centre line), ``physics_error``, ``true_pose`` (noise-free x, y, z, yaw), ``sim_time``,
``course`` (which course: :meth:`awesomedog_gym.suites.CourseSpec.to_dict`, e.g.
``{"suite": "test-medium", "index": 3, "generator_seed": ..., "difficulty": "medium"}``,
``{"generator_seed": 17, "difficulty": "medium"}`` for a generated course,
``{"suite": "course", "index": 0}`` for the original; None for a track of no suite;
``CourseSpec.from_dict(info["course"]).track()`` rebuilds it).

## Keywords
``track``: a packaged track name or a path to a track file (default ``"course"``), a
:class:`~awesomedog_gym.track.Track`, ``"generated"`` or ``"suite:<name>"``;
``difficulty`` (``easy``, ``medium``, ``hard``; with ``track="generated"`` only, and needed
there); ``num_courses`` / ``start_course`` (as Procgen's ``num_levels`` / ``start_level``):
with ``track="generated"`` the course of each reset is generator seed
``TRAIN_SEEDS[start_course + k]``, ``k`` drawn uniformly from ``0..num_courses-1`` with
``np_random`` (``num_courses=0``: unlimited, any train seed from ``start_course`` on; the
generated pool never reaches the test seeds, which only their suites run); with
``track="suite:<name>"`` the k-th reset runs index ``(start_course + k) mod len(suite)``
(``num_courses`` N > 0: ``start_course + (k mod N)``). ``reset(options={"course_index": i})``
runs index ``i`` of the suite (``"generated"``: of ``train-<difficulty>``) instead, without
advancing the cycle. A changed course is compiled at reset, or taken from a cache of the
last ``course_cache_size`` (8) compiled courses (``benchmarks/course_switch.py``); a fixed
track is never rebuilt. ``dynamic_cones`` (free cones that can be knocked over),
``depth`` (True, False or ``(width, height)``), ``depth_every``, ``odometry_noise``,
``odometry_yaw_noise``, ``odometry_z_noise`` (off by default),
``reset_noise_scale`` (joint-angle noise at reset, rad), ``start_jitter`` ((metres, rad)
uniform spawn jitter), ``frame_skip`` (physics steps per action), ``timestep``,
``observe_scan`` (the ``scan`` observation), ``observe_route`` (the ``route`` observation), ``command_slew``, ``render_mode``, ``width``/``height``/``camera_name`` (rendering), ``*_weight``,
``fall_height``, ``gait`` (Parkour-v0 only; a gait whose ``height_scan_pattern`` is set gets
``RobotState.height_scan`` read from the track each step, :mod:`awesomedog_gym.height_scan`).

## Version History
- v0: the original course; generated courses and suites (``track="generated"``,
  ``"suite:<name>"``, ``difficulty``, ``num_courses``, ``start_course``,
  ``course_cache_size``, ``info["course"]``) added without changing the default task,
  which stays v0. ``observe_scan`` (the ``scan`` observation, off by default) added. The action box's amplitude high is 1.6, the gait's clip (it was 2.0, which
  the gait clipped to 1.6: the walk is the same; only ``proprio``'s previous action reads 1.6
  where it read up to 2.0); a divergence in the first step of an episode is now reported (it
  went unseen). ``odometry_z_noise`` (height drift of the pose, off by default) added: with it
  at 0 the observations and random draws are the same as before. ``observe_route`` (the ``route``
  observation, off by default) added. ``command_slew`` (a rate limit on the commanded speed and turn,
  off by default) added. The scripted gait trots with its trunk at ``gait.TROT_HEIGHT`` (0.195 m,
  the standing pose's 0.25 m before): the same commands climb the 0.08-0.10 m steps far more often,
  and every lap differs from those measured before (docs/experiments/trot-height).
"""

from __future__ import annotations

import math
from collections.abc import Hashable
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np
from gymnasium import spaces

from awesomedog_gym.angles import wrap_angle
from awesomedog_gym.control import COMMAND_HIGH, COMMAND_LOW, FRAME_SKIP, PHYSICS_TIMESTEP, slew_command
from awesomedog_gym.course_pool import CoursePool, LRUCache, course_key
from awesomedog_gym.envs.base import DogEnv
from awesomedog_gym.envs.parkour_scan import ParkourScan
from awesomedog_gym.errors import UsageError, check_number, check_pair
from awesomedog_gym.height_scan import HeightScanner
from awesomedog_gym.observation import STATE_DIM, pack_proprio
from awesomedog_gym.physics import FALL_HEIGHT, DogPhysics, yaw_of  # noqa: F401  (yaw_of re-exported)
from awesomedog_gym.progress import CenterlineProgress
from awesomedog_gym.robot import DEFAULT_POSE, N_JOINTS, RobotReader
from awesomedog_gym.sensors import DepthCamera
from awesomedog_gym.suites import CourseSpec
from awesomedog_gym.track import Track
from awesomedog_gym.world import WorldIds, build_world

DEFAULT_DEPTH_SIZE = (320, 240)
# A lap counts only if it was driven along the course: progress (windowed along the centre
# line, so a shortcut outside the cones gains none) within this many metres of the finish.
FINISH_PROGRESS_SLACK = 1.5
# Trunk centre to the farthest robot point (a swinging front foot, 0.42 m) plus a cone's base radius.
CONE_REACH = 0.55
# Compiled courses kept per env (least recently used dropped): a model of the course is about
# 1.6 MB, so 8 cost ~13 MB per env; a suite cycle or a pool of up to 8 courses then never recompiles.
COURSE_CACHE_SIZE = 8
# The keys ``reset(options=...)`` reads.
RESET_OPTIONS = frozenset({"course_index"})


def check_keywords(
    frame_skip: Any,
    depth: Any,
    depth_every: Any,
    odometry_noise: Any,
    odometry_yaw_noise: Any,
    reset_noise_scale: Any,
    start_jitter: Any,
    odometry_z_noise: Any,
    progress_weight: Any,
    cone_hit_weight: Any,
    fall_weight: Any,
    fall_height: Any,
    command_slew: Any = None,
) -> None:
    """Refuse meaningless keywords with one :class:`~awesomedog_gym.errors.UsageError` naming the keyword:
    counts and depth-image sizes are whole numbers >= 1, noise scales, jitters, weights and the fall height
    finite and >= 0, ``command_slew`` None or two rates > 0 (``timestep`` is checked by the world, ``track`` by the track loader, the render view by
    :func:`~awesomedog_gym.rendering.check_view`)."""
    for name, value in (("frame_skip", frame_skip), ("depth_every", depth_every)):
        check_number(name, value, 1, integer=True)
    if not isinstance(depth, bool):
        for i, v in enumerate(check_pair("depth", depth, 1)):
            check_number(f"depth[{i}]", v, integer=True)
    for name, value in (
        ("odometry_noise", odometry_noise),
        ("odometry_yaw_noise", odometry_yaw_noise),
        ("odometry_z_noise", odometry_z_noise),
        ("reset_noise_scale", reset_noise_scale),
        ("progress_weight", progress_weight),
        ("cone_hit_weight", cone_hit_weight),
        ("fall_weight", fall_weight),
        ("fall_height", fall_height),
    ):
        check_number(name, value, 0)
    check_pair("start_jitter", start_jitter, 0)
    if command_slew is not None and min(check_pair("command_slew", command_slew, 0)) <= 0:
        raise UsageError(f"command_slew must be (speed per s, turn per s), both > 0, or None; got {command_slew!r}")


@dataclass(frozen=True)
class _CourseWorld:
    """What a course compiles to, kept in the env's cache: the model and the lookups built from it and the track."""

    track: Track
    model: mujoco.MjModel
    ids: WorldIds
    reader: RobotReader
    progress: CenterlineProgress
    finish_s: float  # m along the centre line
    cone_of_geom: np.ndarray  # geom id -> cone index (-1 if not a cone)
    is_robot_geom: np.ndarray  # geom id -> whether a robot geom
    cone_of_pair: np.ndarray  # (geom a, geom b) -> the cone index of a robot-cone contact between them, else -1
    cone_buckets: dict[tuple[int, int], list[tuple[float, float]]]  # 1 m cell -> cones within CONE_REACH of it

    @classmethod
    def build(cls, track: Track, dynamic_cones: bool, timestep: float | None) -> "_CourseWorld":
        model, ids = build_world(track, dynamic_cones=dynamic_cones, timestep=timestep)
        cone_of_geom = np.full(model.ngeom, -1, dtype=np.int64)
        cone_of_geom[ids.cone_geoms] = np.arange(len(ids.cone_geoms))
        is_robot_geom = np.zeros(model.ngeom, dtype=bool)
        is_robot_geom[ids.robot_geoms] = True
        # a contact's cone as _update_cone_hits read it pair by pair: geom 0's cone if geom 1 is the
        # robot's, then the larger of that and geom 1's cone if geom 0 is the robot's
        a, b = np.meshgrid(np.arange(model.ngeom), np.arange(model.ngeom), indexing="ij")
        cone_of_pair = np.where(is_robot_geom[b], cone_of_geom[a], -1)
        cone_of_pair = np.where(is_robot_geom[a], np.maximum(cone_of_pair, cone_of_geom[b]), cone_of_pair).astype(np.int16)
        buckets: dict[tuple[int, int], list[tuple[float, float]]] = {}
        for cx, cy, _ in track.cones:
            for bx in range(math.floor(cx - CONE_REACH), math.floor(cx + CONE_REACH) + 1):
                for by in range(math.floor(cy - CONE_REACH), math.floor(cy + CONE_REACH) + 1):
                    buckets.setdefault((bx, by), []).append((float(cx), float(cy)))
        progress = CenterlineProgress(track.centerline)
        return cls(
            track,
            model,
            ids,
            RobotReader(model),
            progress,
            progress.project(track.finish_point),
            cone_of_geom,
            is_robot_geom,
            cone_of_pair,
            buckets,
        )


class ParkourEnv(DogEnv):
    """The parkour task with the course's command interface (see the module docstring)."""

    action_kind = "command"

    def __init__(
        self,
        track: str | Track = "course",
        render_mode: str | None = None,
        frame_skip: int = FRAME_SKIP,
        timestep: float = PHYSICS_TIMESTEP,
        depth: bool | tuple[int, int] = True,
        depth_every: int = 1,
        odometry_noise: float = 0.0,
        odometry_yaw_noise: float = 0.0,
        odometry_z_noise: float = 0.0,
        reset_noise_scale: float = 0.0,
        start_jitter: tuple[float, float] = (0.0, 0.0),
        dynamic_cones: bool = False,
        progress_weight: float = 1.0,
        cone_hit_weight: float = 1.0,
        fall_weight: float = 10.0,
        fall_height: float = FALL_HEIGHT,
        width: int = 640,
        height: int = 480,
        camera_name: str = "follow",
        gait: Any = None,
        difficulty: str | None = None,
        num_courses: int = 0,
        start_course: int = 0,
        course_cache_size: int = COURSE_CACHE_SIZE,
        observe_scan: bool = False,
        observe_route: bool = False,
        command_slew: tuple[float, float] | None = None,
    ) -> None:
        check_keywords(
            frame_skip=frame_skip,
            depth=depth,
            depth_every=depth_every,
            odometry_noise=odometry_noise,
            odometry_yaw_noise=odometry_yaw_noise,
            odometry_z_noise=odometry_z_noise,
            reset_noise_scale=reset_noise_scale,
            start_jitter=start_jitter,
            progress_weight=progress_weight,
            cone_hit_weight=cone_hit_weight,
            fall_weight=fall_weight,
            fall_height=fall_height,
            command_slew=command_slew,
        )
        self.courses = CoursePool.from_keywords(track, difficulty, num_courses, start_course)
        self._course_cache: LRUCache[Hashable, _CourseWorld] = LRUCache(course_cache_size)
        self._cycle = 0  # resets so far that took the pool's next course (not an explicit course_index)
        self.timestep = timestep
        self._init_dog(render_mode, width, height, camera_name, frame_skip, fall_height)
        self.odometry_noise = float(odometry_noise)
        self.odometry_yaw_noise = float(odometry_yaw_noise)
        self.odometry_z_noise = float(odometry_z_noise)
        self.reset_noise_scale = float(reset_noise_scale)
        self.start_jitter = (float(start_jitter[0]), float(start_jitter[1]))
        self.progress_weight = progress_weight
        self.cone_hit_weight = cone_hit_weight
        self.fall_weight = fall_weight
        self.dynamic_cones = dynamic_cones
        self._init_action(gait)
        self._init_action_box()
        self.command_slew = None if command_slew is None else check_pair("command_slew", command_slew)
        self.depth_every = int(depth_every)
        self.camera: DepthCamera | None = None
        self._depth_size = None if not depth else (DEFAULT_DEPTH_SIZE if depth is True else depth)
        if not isinstance(observe_scan, bool):
            raise UsageError(f"observe_scan must be true or false, got {observe_scan!r}")
        self._scan = ParkourScan() if observe_scan else None
        if not isinstance(observe_route, bool):
            raise UsageError(f"observe_route must be true or false, got {observe_route!r}")
        self._route = (self._scan or ParkourScan()) if observe_route else None

        self.course: CourseSpec | None = None
        self._load_course(self.courses.first())
        self._init_control_rate()
        self._check_view()  # every course is built with the same cameras and framebuffer
        obs_spaces: dict[str, spaces.Space] = {
            "proprio": spaces.Box(-np.inf, np.inf, (STATE_DIM + self.action_space.shape[0],), np.float32),
            "pose": spaces.Box(-np.inf, np.inf, (4,), np.float32),
        }
        if self.camera is not None:
            w, h = self.camera.intrinsics.width, self.camera.intrinsics.height
            obs_spaces["depth"] = spaces.Box(0.0, self.camera.intrinsics.max_range, (h, w), np.float32)
        if self._scan is not None:
            obs_spaces["scan"] = spaces.Box(-np.inf, np.inf, (self._scan.size,), np.float32)
        if self._route is not None:
            obs_spaces["route"] = spaces.Box(-np.inf, np.inf, (2 * len(self._route.layout.route_ahead),), np.float32)
        self.observation_space = spaces.Dict(obs_spaces)
        self._proprio = np.zeros(STATE_DIM + self.action_space.shape[0], dtype=np.float32)
        self._depth_image: np.ndarray | None = None

    # ------------------------------------------------------------- courses
    def _load_course(self, spec: CourseSpec | None) -> None:
        """Make ``spec`` (None: the pool's fixed track) the current course, compiled or from the cache."""
        if spec is None:
            world = self._course_cache.get_or_make(None, lambda: self._compile(self.courses.fixed))
        else:
            world = self._course_cache.get_or_make(course_key(spec), lambda: self._compile(spec.track()))
        self.course = spec if spec is not None else self.courses.fixed_spec()
        self._course_info = self.course.to_dict() if self.course is not None else None
        self._load_track(world)

    def _compile(self, track: Track) -> _CourseWorld:
        return _CourseWorld.build(track, dynamic_cones=self.dynamic_cones, timestep=self.timestep)

    def _load_track(self, world: _CourseWorld) -> None:
        """Point everything that depends on the track at ``world``: the one place it is set up.

        The model, ids, reader, cone tables and centre line come with ``world`` (cached per
        course); the physics (a new ``MjData``), depth camera binding and height scanner are
        made here (the renderer follows the model by itself).
        """
        self._world = world
        self.track = world.track
        self.ids, self.reader = world.ids, world.reader
        self.physics = DogPhysics(world.model, reader=world.reader)
        self.progress_tracker, self.finish_s = world.progress, world.finish_s
        self._cone_of_geom, self._is_robot_geom, self._cone_buckets = world.cone_of_geom, world.is_robot_geom, world.cone_buckets
        self._cone_of_pair = world.cone_of_pair
        self._cone_hit = np.zeros(len(world.ids.cone_geoms), dtype=bool)
        self._n_cones_hit = 0
        if self._depth_size is not None:
            if self.camera is None:
                w, h = self._depth_size
                self.camera = DepthCamera(self.model, "depth_camera", int(w), int(h))
            else:
                self.camera.bind(self.model)
        pattern = getattr(self.gait, "height_scan_pattern", None)  # a gait that reads the terrain ahead
        self._scanner = HeightScanner(self.track.ground_height, pattern) if pattern is not None else None
        if self._scan is not None:
            self._scan.bind(self.track, world.progress)
        if self._route is not None and self._route is not self._scan:  # with the scan on, the route is its own
            self._route.bind(self.track, world.progress)

    # ------------------------------------------------------------ actions
    def _init_action(self, gait: Any) -> None:
        """Command interface: the scripted gait (or ``gait``) turns commands into joint targets."""
        if gait is None:
            from awesomedog_gym.gait import ScriptedGait

            gait = ScriptedGait()
        self.gait = gait
        self.action_space = spaces.Box(COMMAND_LOW, COMMAND_HIGH, dtype=np.float32)

    def _validate(self, action: Any) -> np.ndarray:
        """The action checked and clipped to the box, then, with ``command_slew``, its speed and turn
        moved at most ``command_slew * dt`` from the last command the gait got (``proprio``'s previous action)."""
        a = super()._validate(action)
        if self.command_slew is None:
            return a
        return slew_command(a, self._prev_action, (self.command_slew[0] * self.dt, self.command_slew[1] * self.dt))

    def _control(self, action: np.ndarray) -> np.ndarray:
        return self.gait.targets(action, self._state)

    def _reset_action(self) -> None:
        self.gait.reset()

    # ------------------------------------------------------------ the task
    def _initialize_episode(self, options: dict[str, Any] | None) -> None:
        """This reset's course, the spawn (with ``start_jitter`` and ``reset_noise_scale``, drawn
        from ``np_random`` in this order: x, y, yaw, joints, odometry direction) and a fresh lap."""
        rng = self.np_random
        self._next_course(options)
        spawn = self.track.spawn
        jx, jyaw = self.start_jitter
        x = spawn.x + rng.uniform(-jx, jx)
        y = spawn.y + rng.uniform(-jx, jx)
        yaw = spawn.yaw + rng.uniform(-jyaw, jyaw)
        ground = self.track.ground_height_at(x, y)
        joints = DEFAULT_POSE + rng.uniform(-self.reset_noise_scale, self.reset_noise_scale, N_JOINTS)
        self.physics.spawn(x, y, yaw, ground, joints)
        self._reset_action()

        self._cone_hit[:] = False
        self._n_cones_hit = 0  # self._cone_hit.sum(), kept as a count
        self._steps = 0
        self._finished = False
        self._fallen = False
        self._lap_time = 0.0
        xy = self.physics.trunk_xy()
        self._progress = self.progress_tracker.project(xy)
        self._prev_xy = xy
        self._prev_action = np.zeros(self.action_space.shape, dtype=np.float32)
        self._odom_offset = np.zeros(3)  # x, y, yaw errors of the pose observation
        self._odom_dir = rng.uniform(-math.pi, math.pi)
        self._odom_z = 0.0  # z error of the pose observation, m
        # The z drift's phase, drawn only with z drift on (the draws without it stay as they were).
        self._odom_z_phase = rng.uniform(-math.pi, math.pi) if self.odometry_z_noise > 0 else 0.0
        self._depth_image = None
        self._state = self.reader.read(self.data, ground, self._scanner)

    def _task_step(self, a: np.ndarray, physics_error: bool):
        xy = self.physics.trunk_xy()
        x, y = xy.tolist()
        ground = self.track.ground_height_at(x, y) if not physics_error else 0.0
        self._state = self.reader.read(self.data, ground, self._scanner)

        new_hits = self._update_cone_hits(xy)
        new_s = self.progress_tracker.project_near(x, y, self._progress) if not physics_error else self._progress
        delta_s = new_s - self._progress
        self._progress = new_s
        if not self._finished:
            self._lap_time = float(self.data.time)
            if self.track.finish.crossed(self._prev_xy, xy) and self._progress >= self.finish_s - FINISH_PROGRESS_SLACK:
                self._finished = True
        fell = self._fell(self._state.height, physics_error)
        self._fallen = self._fallen or fell
        self._update_odometry(xy)
        self._prev_xy = xy
        self._prev_action = a.astype(np.float32)

        reward_progress = self.progress_weight * delta_s
        reward_cones = -self.cone_hit_weight * new_hits
        reward_fall = -self.fall_weight if fell else 0.0
        reward = reward_progress + reward_cones + reward_fall
        terminated = bool(fell or self._finished or physics_error)
        pose = self.true_pose()
        obs = self._observation(pose)
        info = self._info(physics_error=physics_error, pose=pose)
        info["reward_progress"] = reward_progress
        info["reward_cones"] = reward_cones
        info["reward_fall"] = reward_fall
        return obs, reward, terminated, info

    def _next_course(self, options: dict[str, Any] | None) -> None:
        """Switch to this reset's course: ``options["course_index"]`` or the pool's next (drawn
        from ``np_random`` when generated; a fixed track draws nothing and never reloads)."""
        options = options or {}
        unknown = sorted(set(options) - RESET_OPTIONS)
        if unknown:
            raise ValueError(
                f"unknown reset option(s) {', '.join(map(repr, unknown))}; options: {', '.join(sorted(RESET_OPTIONS))}"
            )
        if "course_index" in options:
            spec = self.courses.chosen(options["course_index"])
        elif self.courses.fixed is not None:
            return
        else:
            spec = self.courses.pick(self._cycle, self.np_random)
            self._cycle += 1
        if spec != self.course:
            self._load_course(spec)

    # ----------------------------------------------------------- internals
    def _cones_nearby(self, xy: np.ndarray) -> bool:
        """Whether a static cone stands within the robot's reach (1 m buckets, then exact distances)."""
        x, y = float(xy[0]), float(xy[1])
        r2 = CONE_REACH * CONE_REACH
        for cx, cy in self._cone_buckets.get((math.floor(x), math.floor(y)), ()):
            if (cx - x) * (cx - x) + (cy - y) * (cy - y) < r2:
                return True
        return False

    def _update_cone_hits(self, xy: np.ndarray) -> int:
        ncon = self.data.ncon
        if ncon == 0 or not (self.dynamic_cones or self._cones_nearby(xy)):
            return 0
        g = self.data.contact.geom[:ncon]
        cone = self._cone_of_pair[g[:, 0], g[:, 1]]
        cone = cone[cone >= 0]
        if cone.size == 0:
            return 0
        new = cone[~self._cone_hit[cone]]
        if new.size == 0:
            return 0
        self._cone_hit[new] = True
        n_new = int(np.unique(new).size)
        self._n_cones_hit += n_new
        return n_new

    def _update_odometry(self, xy: np.ndarray) -> None:
        """Grow the pose observation's drift by this step's travel (see the module docstring)."""
        if self.odometry_noise <= 0 and self.odometry_yaw_noise <= 0 and self.odometry_z_noise <= 0:
            return
        step = float(np.linalg.norm(xy - self._prev_xy))
        rng = self.np_random
        self._odom_dir += rng.normal(0.0, 0.3) * math.sqrt(step)
        self._odom_offset[0] += self.odometry_noise * step * math.cos(self._odom_dir)
        self._odom_offset[1] += self.odometry_noise * step * math.sin(self._odom_dir)
        self._odom_offset[2] += self.odometry_yaw_noise * math.sqrt(step) * rng.normal()
        if self.odometry_z_noise > 0:  # drawn after the others: their stream is as without z drift
            self._odom_z_phase += rng.normal(0.0, 0.3) * math.sqrt(step)
            self._odom_z += self.odometry_z_noise * step * math.cos(self._odom_z_phase)

    def _observation(self, pose: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """The observation; ``pose``: :meth:`true_pose` now, if the caller has it."""
        x, y, z, yaw = (self.true_pose() if pose is None else pose).tolist()
        ox, oy, oyaw = self._odom_offset.tolist()
        yaw = wrap_angle(yaw + oyaw)
        obs = {
            "proprio": pack_proprio(self._state, self._prev_action, self._proprio).copy(),
            "pose": np.array((x + ox, y + oy, z + self._odom_z, yaw), dtype=np.float32),
        }
        if self.camera is not None:
            if self._depth_image is None or self._steps % self.depth_every == 0:
                self._depth_image = self.camera.render(self.data)
            obs["depth"] = self._depth_image.copy()
        if self._scan is not None:
            obs["scan"] = self._scan.observe(self.data.qpos[0:3], self.reader.rotation(self.data), self._progress)
        if self._route is not None:
            obs["route"] = self._route.route_points(x + ox, y + oy, yaw, self._progress).ravel().astype(np.float32)
        return obs

    def _info(self, physics_error: bool, pose: np.ndarray | None = None) -> dict[str, Any]:
        """The info of this step; ``pose``: :meth:`true_pose` now, if the caller has it (the info holds a copy)."""
        distance = self.finish_s - self._progress
        return {
            "lap_time": self._lap_time,
            "finished": self._finished,
            "cones_hit": self._n_cones_hit,
            "fallen": self._fallen,
            "progress": self._progress,
            "distance_to_finish": distance if distance > 0.0 else 0.0,
            "physics_error": physics_error,
            "true_pose": self.true_pose() if pose is None else pose.copy(),
            "sim_time": float(self.data.time),
            "course": dict(self._course_info) if self._course_info is not None else None,
        }

    @property
    def cones_hit_mask(self) -> np.ndarray:
        """(N,) bool: which cones of ``track.cones`` were hit this episode."""
        return self._cone_hit.copy()
