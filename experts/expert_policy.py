"""The whole classical stack as one policy: mapping -> costmap -> Dijkstra -> detection -> FSM
-> waypoint -> controller (-> gait, in ParkourJoint-v0).

``ExpertPolicy.predict`` has stable-baselines3's signature, so ``evaluate_policy``, our CLI and
``awesomedog_gym.metrics.run_episode`` take it like any agent. It reads only what a robot has:
the ``pose`` observation (x, y, z, yaw, possibly drifting), ``proprio`` (gravity in the body
frame for roll and pitch; body velocity for the gait) and the ``depth`` image; of the track
it knows the map bounds and the route (the track's centre line, a mission of the kind a
navigation benchmark gives), never the cones or obstacles. The planner's goal is a carrot
``route_lookahead`` m ahead of the dog along the route (the last one past the finish line):
with one fixed goal past the finish, as the original had on its shorter course, the shortest
path on this course runs outside the cones.

Rates (sim time): mapping every ``map_every`` control steps (the env should cast depth at
the same rate: :meth:`ExpertPolicy.env_kwargs`), planning at 5 Hz (``plan_every``).
World frame: x east, y north, metres; yaw rad, 0 along +x, counter-clockwise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace
from typing import Any, Literal

import numpy as np

from awesomedog_gym.control import CONTROL_DT, Command
from awesomedog_gym.experts.controller import ORIGINAL_FIXED_COMMANDS, Controller
from awesomedog_gym.experts.costmap import Costmap, build_costmap, passes_near_obstacle
from awesomedog_gym.experts.detection import ObstacleKind, classify_obstacle, height_profile, original_obstacle_ahead
from awesomedog_gym.experts.mapper import Mapper
from awesomedog_gym.experts.occupancy_grid import OccupancyGrid
from awesomedog_gym.experts.planner import PlanResult, plan_path
from awesomedog_gym.experts.pointcloud import CameraMount, body_rotation_from_yaw_gravity, depth_to_world
from awesomedog_gym.experts.state_machine import FsmInputs, Mode, State, StateMachine
from awesomedog_gym.experts.trajectory import select_waypoint
from awesomedog_gym.observation import SLICES, unpack_proprio
from awesomedog_gym.progress import CenterlineProgress
from awesomedog_gym.renamed import renamed_value
from awesomedog_gym.robot import JOINT_ACTION_SCALE, joint_action_from_targets
from awesomedog_gym.sensors import CameraIntrinsics
from awesomedog_gym.track import Track


#: The original's fixed modes, but the SLOPE mode at speed 0.6 (the original's 1.0 at amplitude 1.2 fell
#: on the hump in our measurements).
OUR_FIXED_COMMANDS = {**ORIGINAL_FIXED_COMMANDS, Mode.SLOPE: Command(0.6, 0.0, 1.2)}

#: The controller modes that climb (fixed speed and raised amplitude).
CLIMB_MODES = (Mode.UPSTAIR, Mode.UPSTAIR_FORWARD, Mode.SLOPE)


def _finite_numbers(value: Any, n: int) -> bool:
    """Whether ``value`` is a list or tuple of ``n`` finite real numbers (bools excluded)."""
    return isinstance(value, (list, tuple)) and len(value) == n and all(
        isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in value)


def merge_fixed_commands(base: dict[Mode, Command], overrides: Any) -> dict[Mode, Command]:
    """``base`` with some fixed-mode commands replaced: ``overrides`` maps a mode (a ``Mode`` or
    its name, e.g. ``"UPSTAIR_FORWARD"``) to a ``Command`` or ``[speed, turn, amplitude]``."""
    if not isinstance(overrides, dict):
        raise ValueError(f"controller.fixed_commands overrides must be an object of mode: [speed, turn, amplitude], got {overrides!r}")
    merged = dict(base)
    for key, value in overrides.items():
        try:
            mode = key if isinstance(key, Mode) else Mode[str(key)]
        except KeyError:
            raise ValueError(f"controller.fixed_commands: unknown mode {key!r}; modes: "
                             f"{', '.join(m.name for m in Mode if m is not Mode.DEFAULT)}") from None
        if mode is Mode.DEFAULT:
            raise ValueError("controller.fixed_commands: DEFAULT is the tracking law, not a fixed command")
        if not isinstance(value, Command):
            if not _finite_numbers(value, 3):
                raise ValueError(f"controller.fixed_commands[{mode.name}] must be [speed, turn, amplitude] "
                                 f"(finite numbers), got {value!r}")
            value = Command(*(float(v) for v in value))
        merged[mode] = value
    return merged


@dataclass
class ExpertConfig:
    """The expert's knobs; the original's values where the original had one.

    ``depth_size`` (width, height) px and ``map_every`` (control steps) set the perception
    rate; ``map_max_range`` m: points farther away only clear space (octomap_server's
    max_range; the original's 15 m; a sweep of 3/4/5/6/15 m over 20 jittered laps, half with
    odometry drift, gave 11/10/14/10/12 clean laps, within the noise of 20 laps, so the
    original's value stays); ``plan_every`` control steps between replans (10 = 5 Hz at 50 Hz control);
    ``map1_min_z``/``map2_min_z``/``max_z`` the projection bands (m); ``inflation_radius``
    and ``cost_scaling_factor`` as costmap_2d; ``detection`` "original" (the original's occupancy
    rule, kinds by order; "seed", its old name, is accepted with a DeprecationWarning) or
    "classify" (step/slope/stair from the height profile);
    ``climb_backwards`` the original's UPSTAIR trick; ``heading_source`` "velocity" (the original)
    or "yaw"; ``goal_offset`` m past the finish line's middle (along its crossing direction) for the final goal
    (0.8 m: with 0.5 m a dog whose odometry had drifted 0.5 m reached END before the line);
    ``route_lookahead`` m along the route for the planner's goal; ``allow_unknown`` lets
    paths cross unknown cells as navfn does by default; ``plan_margin`` m around
    the box of dog and goal that the costmap and Dijkstra cover (None: the whole map; the
    window makes a replan several times cheaper); ``detection_offset`` m of
    the path skipped before the original's 10 detection points (the original started at the body
    centre; our dog's front feet are 0.25 m ahead of it and reached the step's riser
    before the rule fired); ``steer_climb``: in the forward climbing modes (SLOPE,
    UPSTAIR_FORWARD) keep the mode's speed and amplitude but steer along the path (turn
    limited to ``climb_max_turn``) instead of the original's fixed zero turn, under which our
    dog drifted off the side of the hump; ``waypoint_ahead`` (min, max) m of the waypoint
    ahead on the path (the original: 0.4..1.0 m; nearer cuts corners less with our dog's wide
    turns); ``corner_speed`` (at a bend of ``corner_full_bend`` rad or more, straight) speed
    limits interpolated by the path's heading change over the next ``corner_lookahead`` m
    (None: off; at 90 degrees for the full limit the dog still ran wide into the east wall
    of the 0.78 m diagonal corridor on 4 of 10 jittered starts; the narrow
    0.76-0.78 m corridors at the north end need the dog slow in their bends);
    ``narrow_speed`` (speed m/s, clearance m): the speed limit while the path over the next
    ``corner_lookahead`` m passes within ``clearance`` of an obstacle cell of the last
    replan's costmap (read from its inflation costs; None: off): a slowdown for narrow
    passages whatever their bends;
    ``slew_rates`` (speed, turn) per second: the most the command may change (None: off;
    the trot pitched over when the turn command flipped sign within a few steps at 0.7 m/s);
    ``climb_exit_brake``: leaving a climbing mode, the speed drops at once to what the path
    law asks instead of at the slew rate (the climb's fixed 1.0 at amplitude 1.4 moves the dog
    at about 0.9 m/s; slewed down, it ran on 0.3 m past the stair before slowing, into the
    outer wall of the diagonal corridor there);
    ``stuck_time``/``backup_time`` s: following the path without moving 5 cm for
    ``stuck_time`` (a leg caught on a cone) backs the dog up for ``backup_time`` (0 turns it
    off; not in the original); ``clear_ahead``/``min_climb`` m: a climbing state ends, after at
    least ``min_climb``, once map 2 is clear from 0.35 m behind the trunk centre (the rear
    feet) to ``clear_ahead`` ahead (None: the distance rule alone); ``inscribed_radius`` m
    (None: the original footprint's 0.1 m; our dog with legs is 0.38 m wide, so a cone gap
    needs 0.19 m plus a cone's base radius on each side); ``fsm`` keywords of the state
    machine (the original's 1.2 m of SLOPE and our 1.0 m default of UPSTAIR end on the obstacle
    when detection fires ~0.55 m before it: 1.2 m long step and stair need 2.0 m, the
    1.0 m hump 1.6 m; detection looks ``detection_offset`` m ahead on the path, so the
    original's cooldown after a climb is not needed and would miss the hump 0.74 m after the step).
    """

    depth_size: tuple[int, int] = (120, 90)
    map_every: int = 10
    plan_every: int = 10
    map_resolution: float = 0.05
    map_max_range: float = 15.0
    map1_min_z: float = 0.10
    map2_min_z: float = 0.0
    max_z: float = 5.0
    backend: Literal["numpy", "octomap"] = "numpy"
    inflation_radius: float = 0.5
    cost_scaling_factor: float = 2.0
    inscribed_radius: float | None = 0.25  # None: from the original's footprint (0.1 m)
    relaxed_inscribed_radius: float | None = 0.12  # the retry when no path is found (None: no retry)
    detection: Literal["original", "classify"] = "classify"
    climb_backwards: bool = False
    heading_source: Literal["yaw", "velocity"] = "yaw"
    goal_offset: float = 0.8
    route_lookahead: float = 4.0
    allow_unknown: bool = True
    plan_margin: float | None = 1.5
    detection_offset: float = 0.3
    steer_climb: bool = True
    waypoint_ahead: tuple[float, float] = (0.3, 0.6)
    corner_speed: tuple[float, float] | None = (0.2, 0.7)
    corner_lookahead: float = 1.0
    narrow_speed: tuple[float, float] | None = None  # (speed m/s, clearance m); None: off
    corner_full_bend: float = math.pi / 3
    stuck_time: float = 2.0
    slew_rates: tuple[float, float] | None = (2.0, 15.0)
    clear_ahead: float | None = 0.4
    min_climb: float = 0.8
    backup_time: float = 1.0
    climb_max_turn: float = 2.0
    climb_exit_brake: bool = False
    detection_region: tuple[float, float, float, float] | None = None  # x_min, x_max, y_min, y_max; None: everywhere
    controller: dict[str, Any] = field(default_factory=lambda: {"law": "tuned", "max_speed": 0.7, "slow_cos": 0.6, "turn_gain": 12.0,
                                                               "fixed_commands": OUR_FIXED_COMMANDS})
    fsm: dict[str, Any] = field(default_factory=lambda: {"upstair_distance": 2.0, "slope_distance": 1.6, "detection_cooldown": 0.0})

    def __post_init__(self) -> None:
        self.detection = renamed_value(self.detection, "ExpertConfig.detection", stacklevel=5)
        if self.narrow_speed is not None:
            ns = tuple(self.narrow_speed)
            if not _finite_numbers(ns, 2) or not all(v > 0 for v in ns):
                raise ValueError(f"ExpertConfig.narrow_speed must be (speed m/s, clearance m), both > 0, or None; got {self.narrow_speed!r}")

    def with_overrides(self, overrides: dict[str, Any]) -> "ExpertConfig":
        """A copy with some fields replaced (e.g. parsed from JSON). ``controller`` and ``fsm``
        are merged key by key into the current dicts (``controller.fixed_commands`` too, by mode
        name: ``{"UPSTAIR_FORWARD": [0.7, 0, 1.4]}`` replaces that mode's command only); lists
        become tuples where the field is a tuple. Unknown fields raise ``ValueError`` naming them and the known ones."""
        if not isinstance(overrides, dict):
            raise ValueError(f"expert config overrides must be an object/dict, got {type(overrides).__name__}")
        known = {f.name for f in fields(self)}
        bad = sorted(set(overrides) - known)
        if bad:
            raise ValueError(f"unknown ExpertConfig field(s) {', '.join(bad)}; known: {', '.join(sorted(known))}")
        changes: dict[str, Any] = {}
        types = {f.name: str(f.type) for f in fields(self)}
        for name, value in overrides.items():
            current = getattr(self, name)
            if name in ("controller", "fsm"):
                if not isinstance(value, dict):
                    raise ValueError(f"ExpertConfig.{name} overrides must be an object, got {value!r}")
                if name == "controller" and "fixed_commands" in value:
                    base = current.get("fixed_commands", OUR_FIXED_COMMANDS)
                    value = {**value, "fixed_commands": merge_fixed_commands(base, value["fixed_commands"])}
                value = {**current, **value}
            elif isinstance(value, list) and (isinstance(current, tuple) or types[name].startswith("tuple")):
                value = tuple(value)
            changes[name] = value
        return replace(self, **changes)


@dataclass
class ExpertTelemetry:
    """What happened, for plots and videos: world-frame trajectory, states, plans."""

    positions: list[tuple[float, float]] = field(default_factory=list)
    states: list[int] = field(default_factory=list)
    targets: list[tuple[float, float]] = field(default_factory=list)
    plans: list[np.ndarray] = field(default_factory=list)
    commands: list[tuple[float, float, float]] = field(default_factory=list)
    detections: list[tuple[float, float, str]] = field(default_factory=list)
    unclassified: int = 0  # rule firings the height profile could not classify
    recoveries: int = 0  # times the dog was stuck and backed up
    relaxed_plans: int = 0  # plans found only with the relaxed inscribed radius


class ExpertPolicy:
    """The classical expert. Build it with :meth:`for_env`, or from a track and camera intrinsics."""

    def __init__(
        self,
        track: Track,
        intrinsics: CameraIntrinsics,
        mount: CameraMount = CameraMount(),
        config: ExpertConfig | None = None,
        gait: Any = None,
        action_kind: Literal["command", "joint"] = "command",
        control_dt: float = CONTROL_DT,
        joint_action_scale: float = JOINT_ACTION_SCALE,
    ) -> None:
        self.config = config or ExpertConfig()
        c = self.config
        self.track = track
        self.intrinsics = intrinsics
        self.mount = mount
        self.action_kind = action_kind
        self.control_dt = control_dt
        self.joint_action_scale = joint_action_scale
        if action_kind == "joint" and gait is None:
            from awesomedog_gym.gait import ScriptedGait

            gait = ScriptedGait()
        if action_kind == "joint" and getattr(gait, "height_scan_pattern", None) is not None:
            raise ValueError("this gait reads a height scan of the terrain, which ParkourJoint-v0's observation does not "
                             "carry: give the gait to Parkour-v0 (gym.make(..., gait=gait)), which scans the track for it")
        self.gait = gait
        self.controller = Controller(heading_source=c.heading_source, **c.controller)
        self.env: Any = None  # set by for_env: the env whose current track the expert follows
        self._set_track(track)
        self.reset()

    def _set_track(self, track: Track) -> None:
        """Build what depends on the track: the mapper over its bounds, the route (centre line,
        then the final goal ``goal_offset`` m past the finish) and the state machine's initial yaw (the spawn's)."""
        c = self.config
        self.track = track
        self.mapper = Mapper(
            bounds=track.bounds,
            resolution=c.map_resolution,
            backend=c.backend,
            map1_z=(c.map1_min_z, c.max_z),
            map2_z=(c.map2_min_z, c.max_z),
            max_range=c.map_max_range,
            mount=self.mount,
        )
        self.final_goal = track.finish_point + c.goal_offset * np.asarray(track.finish.direction)
        route = np.vstack([track.centerline, self.final_goal])
        self.route = CenterlineProgress(route)
        self._route_points = route
        self.fsm = StateMachine(detection=c.detection, climb_backwards=c.climb_backwards, initial_yaw=track.spawn.yaw, **c.fsm)

    def _follow_env(self) -> bool:
        """With an env (:meth:`for_env`) whose course changed since, rebuild for its current track; True if it did."""
        current = getattr(self.env, "track", None) if self.env is not None else None
        if current is None or current is self.track:
            return False
        self._set_track(current)
        return True

    @classmethod
    def for_env(cls, env: Any, gait: Any = None, config: ExpertConfig | None = None) -> "ExpertPolicy":
        """An expert for a (wrapped) Parkour-v0 / ParkourJoint-v0 env: track, camera and interface from it.
        It keeps a reference to the env and follows its course when a reset changes it."""
        u = env.unwrapped
        if getattr(u, "camera", None) is None:
            raise ValueError("the expert needs the depth camera: make the env with depth=True or depth=(width, height)")
        if u.action_kind == "command" and gait is not None:
            raise ValueError("in Parkour-v0 the env's gait walks the dog: pass gait= to gym.make, or use ParkourJoint-v0")
        config = config or ExpertConfig(depth_size=(u.camera.intrinsics.width, u.camera.intrinsics.height), map_every=u.depth_every)
        expert = cls(
            u.track, u.camera.intrinsics, CameraMount.from_model(u.model), config=config, gait=gait,
            action_kind=u.action_kind, control_dt=u.dt, joint_action_scale=getattr(u, "action_scale", JOINT_ACTION_SCALE),
        )
        expert.env = u  # the env may change its course at reset (track="generated" or "suite:..."): follow it
        return expert

    @staticmethod
    def env_kwargs(config: ExpertConfig | None = None) -> dict[str, Any]:
        """The env keywords that give the expert the camera it expects (resolution and rate)."""
        c = config or ExpertConfig()
        return {"depth": tuple(c.depth_size), "depth_every": c.map_every}

    # ------------------------------------------------------------------ API
    def reset(self) -> None:
        """Clear maps, plan, state machine, gait and telemetry; an expert made by :meth:`for_env`
        first rebuilds for the env's track if the env changed course (see :meth:`predict`)."""
        if not self._follow_env():
            self.mapper.reset()
        self.fsm.reset()
        if self.gait is not None:
            self.gait.reset()
        self.plan: PlanResult | None = None
        self.costmap: Costmap | None = None  # the costmap the current plan was found on
        self.route_s: float | None = None
        self.goal = self.final_goal.copy()
        self.step_count = 0
        self.state = State.SET_YAW
        self.mode = Mode.STOP
        self.no_path = False
        self.last_points: np.ndarray | None = None
        self._kind = ObstacleKind.NONE
        self._kind_frame = -1
        self._stuck_anchor = (0.0, 0.0, 0)
        self._backup_left = 0
        self.telemetry = ExpertTelemetry()
        self._last_command = Command(0.0, 0.0, 1.0)

    def predict(
        self,
        observation: dict[str, np.ndarray],
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        """One control step: the command (Parkour-v0) or joint action (ParkourJoint-v0).

        Takes one observation, or a batch of one as a ``DummyVecEnv`` gives it (SB3's
        ``evaluate_policy``); the action comes back batched alike. At an episode's first step
        (``episode_start``, or the first call after :meth:`reset`) an expert made by
        :meth:`for_env` re-reads the env's track and, if the course changed, rebuilds its
        mapper, route, final goal and state machine for it.
        """
        if np.ndim(observation["pose"]) == 2:
            if np.shape(observation["pose"])[0] != 1:
                raise ValueError("ExpertPolicy drives one robot: use a vector env with n_envs=1")
            single = {k: np.asarray(v)[0] for k, v in observation.items()}
            action, state = self.predict(single, state, episode_start, deterministic)
            return action[None], state
        if episode_start is not None and bool(np.asarray(episode_start).reshape(-1)[0]) and self.step_count > 0:
            self.reset()
        elif self.step_count == 0 and self._follow_env():
            # An episode's first step: the env's reset may have changed the course after our reset()
            # (metrics.run_episode resets the policy, then the env).
            self.reset()
        if "depth" not in observation:
            raise ValueError("the expert needs observation['depth']: make the env with depth=True or depth=(width, height)")
        pose = np.asarray(observation["pose"], dtype=float)
        proprio = np.asarray(observation["proprio"], dtype=float)
        if not (np.all(np.isfinite(pose)) and np.all(np.isfinite(proprio))):
            raise ValueError("observation has non-finite pose or proprio")
        x, y, z, yaw = pose
        gravity = proprio[SLICES["gravity"]]
        rot = body_rotation_from_yaw_gravity(yaw, gravity)
        position = np.array([x, y, z])
        c = self.config

        if self.step_count % c.map_every == 0:
            points, origin = depth_to_world(np.asarray(observation["depth"]), self.intrinsics, position, rot, self.mount)
            self.mapper.insert_points(points, origin)
            self.last_points = points
        if self.plan is None or self.step_count % c.plan_every == 0:
            self._replan(x, y)

        path = self.plan.path if (self.plan is not None and self.plan.found) else None
        inputs = FsmInputs(
            x=x, y=y, yaw=yaw, path=path,
            distance_to_goal=float(np.hypot(*(self.final_goal - (x, y)))),
            detection_enabled=self._detection_enabled(x, y),
        )
        if path is not None and inputs.detection_enabled:
            # The original's occupancy rule on map 2 triggers; "classify" then tells step, stair or
            # slope from the height profile of the latest point cloud along the path.
            ahead = self._path_ahead(path, c.detection_offset)
            inputs.obstacle_ahead = original_obstacle_ahead(self.mapper.map2, ahead)
            if c.detection == "classify" and inputs.obstacle_ahead:
                inputs.obstacle_kind = self._classify(path)
        if self.fsm.state in (State.UPSTAIR, State.SLOPE):
            inputs.past_obstacle = self._past_obstacle(x, y, yaw, path)
        out = self.fsm.step(inputs)
        previous_mode = self.mode
        self.state, self.mode = out.state, out.mode
        for before, cond, after in out.transitions:
            if cond.name.startswith("OBSTACLE"):
                self.telemetry.detections.append((x, y, cond.name))

        target = None
        if out.state is State.SET_YAW:
            command = self.controller.set_yaw_command(yaw, out.target_yaw)
        elif out.mode is Mode.DEFAULT:
            if out.target_xy is not None:
                target = out.target_xy
            elif path is not None:
                target = self._waypoint(path, x, y, yaw, out.state)
            command = self.controller.command(Mode.DEFAULT, (x, y), target, yaw=yaw,
                                              velocity_xy=self._velocity_world(proprio, rot))
            if target is None:
                command = self.controller.command(Mode.STOP)
            elif path is not None:
                limit = self._corner_speed_limit(path, x, y) if c.corner_speed is not None else math.inf
                if c.narrow_speed is not None and self._narrow_ahead(path, x, y):
                    limit = min(limit, c.narrow_speed[0])
                command = Command(min(command.speed, limit), command.turn, command.amplitude)
        else:
            command = self.controller.command(out.mode)
            if c.steer_climb and out.mode in (Mode.SLOPE, Mode.UPSTAIR_FORWARD) and path is not None:
                target = self._waypoint(path, x, y, yaw, out.state)
                steer = self.controller.command(Mode.DEFAULT, (x, y), target, yaw=yaw)
                turn = float(np.clip(steer.turn, -c.climb_max_turn, c.climb_max_turn))
                command = Command(command.speed, turn, command.amplitude)
        if out.mode is Mode.DEFAULT:
            command = self._stuck_check(x, y, command)
        command = self._slew(command, previous_mode)
        self._last_command = command
        self._record(x, y, target, command)
        self.step_count += 1
        action = command.as_array().astype(np.float32)
        if self.action_kind == "joint":
            robot_state = unpack_proprio(proprio, time=self.step_count * self.control_dt)
            action = joint_action_from_targets(self.gait.targets(action, robot_state), self.joint_action_scale)
        return action, state

    # ------------------------------------------------------------ internals
    def _route_goal(self, x: float, y: float) -> np.ndarray:
        """The carrot ``route_lookahead`` m ahead of the dog's projection on the route."""
        self.route_s = self.route.project(np.array([x, y]), self.route_s)
        s_goal = min(self.route_s + self.config.route_lookahead, self.route.length)
        if s_goal >= self.route.length - 1e-9:
            return self.final_goal.copy()
        k = int(np.searchsorted(self.route.s0, s_goal, side="right") - 1)
        t = (s_goal - self.route.s0[k]) / self.route.seg_len[k]
        return self.route.start[k] + t * self.route.seg[k]

    def _planning_window(self, x: float, y: float) -> OccupancyGrid:
        """Map 1 cropped to the box around the dog and the goal, ``plan_margin`` m wider."""
        m = self.config.plan_margin
        if m is None:
            return self.mapper.map1
        gx, gy = self.goal
        return self.mapper.map1.crop(min(x, gx) - m, min(y, gy) - m, max(x, gx) + m, max(y, gy) + m)

    def _replan(self, x: float, y: float) -> None:
        """Plan to the route carrot; with no path, retry once with the lethal radius relaxed.

        The relaxed retry is our recovery (move_base would clear its costmap): cones seen
        from a drifting pose smear over a few cells and can close a 0.78 m corridor at the
        full inscribed radius. Both attempts failing is reported as no path.
        """
        self.goal = self._route_goal(x, y)
        window = self._planning_window(x, y)
        c = self.config
        radii = [c.inscribed_radius]
        if c.relaxed_inscribed_radius is not None:
            radii.append(c.relaxed_inscribed_radius)
        for k, radius in enumerate(radii):
            costmap = build_costmap(window, inflation_radius=c.inflation_radius, cost_scaling_factor=c.cost_scaling_factor,
                                    inscribed_radius=radius)
            try:
                self.plan = plan_path(costmap, (x, y), self.goal, allow_unknown=c.allow_unknown, goal_snap_radius=0.5)
            except ValueError as exc:  # the dog (by its drifting odometry) left the map
                self.plan = PlanResult(False, np.zeros((0, 2)), float("inf"), str(exc))
            if self.plan.found:
                self.costmap = costmap
                if k:
                    self.telemetry.relaxed_plans += 1
                break
        self.no_path = not self.plan.found
        if self.plan.found:
            self.telemetry.plans.append(self.plan.path.copy())

    def _waypoint(self, path: np.ndarray, x: float, y: float, yaw: float, state: State) -> np.ndarray:
        c = self.config
        return select_waypoint(path, (x, y), (math.cos(yaw), math.sin(yaw)), min_ahead=c.waypoint_ahead[0],
                               max_ahead=c.waypoint_ahead[1], state=state).xy

    def _path_window(self, path: np.ndarray, x: float, y: float) -> np.ndarray:
        """The path from its point nearest the dog over the next ``corner_lookahead`` m."""
        rel = path - (x, y)
        seg = path[int(np.argmin(np.einsum("ij,ij->i", rel, rel))):]
        arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(seg, axis=0), axis=1))])
        return seg[arc <= self.config.corner_lookahead]

    def _narrow_ahead(self, path: np.ndarray, x: float, y: float) -> bool:
        """Whether the path ahead passes within ``narrow_speed[1]`` m of an obstacle cell of the
        plan's costmap (its inflation cost at that distance or more, unknown cells aside)."""
        if self.costmap is None:
            return False
        return passes_near_obstacle(self.costmap, self._path_window(path, x, y), self.config.narrow_speed[1],
                                    self.config.cost_scaling_factor)

    def _corner_speed_limit(self, path: np.ndarray, x: float, y: float) -> float:
        """Speed limit before a bend: from the path's heading change over the next ``corner_lookahead`` m."""
        c = self.config
        seg = self._path_window(path, x, y)
        if len(seg) < 3:
            return 1.0
        d = np.diff(seg, axis=0)
        headings = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
        bend = float(np.ptp(headings))
        lo, hi = c.corner_speed
        return float(hi - (hi - lo) * min(1.0, bend / c.corner_full_bend))

    def _slew(self, command: Command, previous_mode: Mode) -> Command:
        """Limit how fast speed and turn may change (per second: ``slew_rates``); with
        ``climb_exit_brake`` not the speed's fall when ``previous_mode`` (the last step's) climbed."""
        if self.config.slew_rates is None:
            return command
        ds, dt = (r * self.control_dt for r in self.config.slew_rates)
        last = self._last_command
        brake = -math.inf if self.config.climb_exit_brake and previous_mode in CLIMB_MODES else -ds
        speed = last.speed + float(np.clip(command.speed - last.speed, brake, ds))
        turn = last.turn + float(np.clip(command.turn - last.turn, -dt, dt))
        return Command(speed, turn, command.amplitude)

    def _stuck_check(self, x: float, y: float, command: Command) -> Command:
        """Back up for ``backup_time`` s when forward commands moved the dog under 5 cm in ``stuck_time`` s."""
        c = self.config
        if self._backup_left > 0:
            self._backup_left -= 1
            return Command(-0.5, 0.0, command.amplitude)
        if command.speed <= 0.05 or c.stuck_time <= 0:
            self._stuck_anchor = (x, y, self.step_count)
            return command
        ax, ay, k = self._stuck_anchor
        if math.hypot(x - ax, y - ay) > 0.05:
            self._stuck_anchor = (x, y, self.step_count)
        elif (self.step_count - k) * self.control_dt >= c.stuck_time:
            self._backup_left = int(c.backup_time / self.control_dt)
            self._stuck_anchor = (x, y, self.step_count + self._backup_left)
            self.telemetry.recoveries += 1
        return command

    def _past_obstacle(self, x: float, y: float, yaw: float, path: np.ndarray | None) -> bool | None:
        """Leave a climbing state when map 2 is clear under the dog (rear feet included) and
        ``clear_ahead`` m ahead, after at least ``min_climb`` m; the state machine's distance
        rule (``fsm`` upstair/slope distance) stays as the upper bound."""
        c = self.config
        if c.clear_ahead is None:
            return None
        travelled = self.fsm.distance_in_state(FsmInputs(x=x, y=y, yaw=yaw))
        limit = self.fsm.upstair_distance if self.fsm.state is State.UPSTAIR else self.fsm.slope_distance
        if travelled >= limit:
            return True
        if travelled < c.min_climb:
            return False
        h = np.array([math.cos(yaw), math.sin(yaw)])
        s = np.arange(-0.35, c.clear_ahead + 1e-9, self.config.map_resolution)
        pts = np.array([x, y]) + s[:, None] * h
        if path is not None and len(path):
            arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])
            pts = np.vstack([pts, path[arc <= c.clear_ahead]])
        return bool(np.all(self.mapper.map2.value_at(pts[:, 0], pts[:, 1]) != 100))

    @staticmethod
    def _path_ahead(path: np.ndarray, offset: float) -> np.ndarray:
        """The path without its first ``offset`` metres."""
        if offset <= 0 or len(path) < 2:
            return path
        arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])
        return path[arc >= offset]

    def _detection_enabled(self, x: float, y: float) -> bool:
        r = self.config.detection_region
        return r is None or (r[0] <= x <= r[1] and r[2] <= y <= r[3])

    def _classify(self, path: np.ndarray) -> ObstacleKind:
        """The obstacle kind along the path from the latest point cloud (cached per frame)."""
        if self._kind_frame == self.mapper.frames_inserted:
            return self._kind
        self._kind_frame = self.mapper.frames_inserted
        if self.last_points is None or len(self.last_points) == 0:
            self._kind = ObstacleKind.NONE
        else:
            s, zprof = height_profile(self.last_points, path)
            self._kind = classify_obstacle(s, zprof)
        if self._kind is ObstacleKind.NONE:
            # The original's rule saw something the profile cannot name (it may lie beyond the
            # latest frame): climb it as a step, the mode that also gets over a slope.
            self._kind = ObstacleKind.STEP
            self.telemetry.unclassified += 1
        return self._kind

    @staticmethod
    def _velocity_world(proprio: np.ndarray, rot: np.ndarray) -> np.ndarray:
        return (rot @ proprio[SLICES["lin_vel"]])[:2]

    def _record(self, x: float, y: float, target: np.ndarray | None, command: Command) -> None:
        t = self.telemetry
        t.positions.append((float(x), float(y)))
        t.states.append(int(self.state))
        t.targets.append((float(target[0]), float(target[1])) if target is not None else (math.nan, math.nan))
        t.commands.append((command.speed, command.turn, command.amplitude))

    @property
    def info(self) -> dict[str, Any]:
        """The expert's current state, mode and whether it has a path (for ``info``-like logging)."""
        return {"expert_state": self.state.name, "expert_mode": self.mode.name, "no_path": self.no_path}

    @property
    def map1(self) -> OccupancyGrid:
        return self.mapper.map1

    @property
    def map2(self) -> OccupancyGrid:
        return self.mapper.map2

    def plot_lap(self, path: str) -> None:
        """Top-down figure of the last lap: map 1 and map 2, cones, plans, trajectory by FSM state."""
        from awesomedog_gym.experts.visualise import plot_lap

        plot_lap(self, path)
