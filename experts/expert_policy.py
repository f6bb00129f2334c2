"""The whole classical stack as one policy, in four stages run once per control step:

- perception (:mod:`~awesomedog_gym.experts.perception`): depth -> point cloud -> voxel map -> map 1 and map 2;
- planning (:mod:`~awesomedog_gym.experts.planning`): route goal -> costmap -> Dijkstra path;
- behaviour (:mod:`~awesomedog_gym.experts.behaviour`): obstacle detection, climb exit -> state machine;
- control (:mod:`~awesomedog_gym.experts.control_stage`): waypoint law, speed limits, stuck recovery,
  slew -> the gait command (-> the gait's joint targets, in ParkourJoint-v0).

``ExpertPolicy.predict`` only orchestrates them; each stage's config (one default per value) is
part of :class:`~awesomedog_gym.experts.expert_config.ExpertConfig`. ``predict`` has
stable-baselines3's signature, so ``evaluate_policy``, our CLI and
``awesomedog_gym.metrics.run_episode`` take it like any agent. It reads only what a robot has:
the ``pose`` observation (x, y, z, yaw, possibly drifting), ``proprio`` (gravity in the body
frame for roll and pitch; body velocity for the gait) and the ``depth`` image; of the track
it knows the map bounds and the route (the track's centre line, a mission of the kind a
navigation benchmark gives), never the cones or obstacles.

Rates (sim time): mapping every ``perception.map_every`` control steps (the env should cast depth
at the same rate: :meth:`ExpertPolicy.env_kwargs`), planning every ``planning.planner.plan_every``.
World frame: x east, y north, metres; yaw rad, 0 along +x, counter-clockwise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable, Literal

import numpy as np

from awesomedog_gym.control import CONTROL_DT, Command
from awesomedog_gym.experts.behaviour import Behaviour
from awesomedog_gym.experts.control_stage import CLIMB_MODES, Control
from awesomedog_gym.experts.controller import Controller, merge_fixed_commands
from awesomedog_gym.experts.costmap import Costmap
from awesomedog_gym.experts.expert_config import ExpertConfig
from awesomedog_gym.experts.mapper import Mapper
from awesomedog_gym.experts.occupancy_grid import OccupancyGrid
from awesomedog_gym.experts.perception import Perception, PerceptionConfig
from awesomedog_gym.experts.planner import PlanResult
from awesomedog_gym.experts.planning import Planning
from awesomedog_gym.experts.pointcloud import CameraMount, body_rotation_from_yaw_gravity
from awesomedog_gym.experts.state_machine import Mode, State, StateMachine
from awesomedog_gym.observation import SLICES, unpack_proprio
from awesomedog_gym.robot import JOINT_ACTION_SCALE, joint_action_from_targets
from awesomedog_gym.sensors import CameraIntrinsics
from awesomedog_gym.track import Track

__all__ = ["CLIMB_MODES", "ExpertConfig", "ExpertPolicy", "ExpertTelemetry", "merge_fixed_commands"]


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
        self.track = track
        self.intrinsics = intrinsics
        self.mount = mount
        self.action_kind = action_kind
        self.control_dt = control_dt
        self.joint_action_scale = joint_action_scale
        if action_kind == "joint" and gait is None:
            from awesomedog_gym.gait import ScriptedGait
            from awesomedog_gym.robot import NOMINAL_HEIGHT

            # ParkourJoint-v0's actions are offsets of at most action_scale (0.6 rad) from the standing
            # pose; the trot's own height (TROT_HEIGHT) bends the knees past that, so here it trots
            # at the standing height, whose targets the box holds.
            gait = ScriptedGait(height=NOMINAL_HEIGHT)
        if action_kind == "joint" and getattr(gait, "height_scan_pattern", None) is not None:
            raise ValueError(
                "this gait reads a height scan of the terrain, which ParkourJoint-v0's observation does not "
                "carry: give the gait to Parkour-v0 (gym.make(..., gait=gait)), which scans the track for it"
            )
        self.gait = gait
        self.control = Control(self.config.control, control_dt, self.config.planning.costmap.cost_scaling_factor)
        self.env: Any = None  # set by for_env: the env whose current track the expert follows
        #: Called at the end of every :meth:`predict` with the expert and the observation it acted on
        #: (a recorder of what it saw and decided, e.g. :mod:`awesomedog_gym.experts.rerun_log`); None: nothing.
        self.on_predict: Callable[["ExpertPolicy", dict[str, np.ndarray]], None] | None = None
        self._set_track(track)
        self.reset()

    def _set_track(self, track: Track) -> None:
        """Build the stages that depend on the track: perception (the map over its bounds), planning
        (its route and final goal) and behaviour (the state machine's initial yaw, the spawn's)."""
        c = self.config
        self.track = track
        self.perception = Perception(c.perception, self.intrinsics, self.mount, track.bounds, track.cone_shape)
        self.planning = Planning(c.planning, track)
        self.behaviour = Behaviour(c.behaviour, initial_yaw=track.spawn.yaw)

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
        config = config or ExpertConfig(
            perception=PerceptionConfig(
                depth_size=(u.camera.intrinsics.width, u.camera.intrinsics.height), map_every=u.depth_every
            )
        )
        expert = cls(
            u.track,
            u.camera.intrinsics,
            CameraMount.from_model(u.model),
            config=config,
            gait=gait,
            action_kind=u.action_kind,
            control_dt=u.dt,
            joint_action_scale=getattr(u, "action_scale", JOINT_ACTION_SCALE),
        )
        expert.env = u  # the env may change its course at reset (track="generated" or "suite:..."): follow it
        return expert

    @staticmethod
    def env_kwargs(config: ExpertConfig | None = None) -> dict[str, Any]:
        """The env keywords that give the expert the camera it expects (resolution and rate)."""
        p = (config or ExpertConfig()).perception
        return {"depth": tuple(p.depth_size), "depth_every": p.map_every}

    # ------------------------------------------------------------------ API
    def reset(self) -> None:
        """Clear maps, plan, state machine, control state, gait and telemetry; an expert made by
        :meth:`for_env` first rebuilds for the env's track if the env changed course (see :meth:`predict`)."""
        if not self._follow_env():
            self.perception.reset()
        self.planning.reset()
        self.behaviour.reset()
        self.control.reset()
        if self.gait is not None:
            self.gait.reset()
        self.step_count = 0
        self.state = State.SET_YAW
        self.mode = Mode.STOP
        self.telemetry = ExpertTelemetry()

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
        perception, planning and behaviour for it.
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
        if not (np.isfinite(pose).all() and np.isfinite(proprio).all()):
            raise ValueError("observation has non-finite pose or proprio")
        x, y, z, yaw = pose
        gravity = proprio[SLICES["gravity"]]
        rot = body_rotation_from_yaw_gravity(yaw, gravity)
        step, tel = self.step_count, self.telemetry

        if self.perception.due(step):
            self.perception.observe(observation["depth"], np.array([x, y, z]), rot)
        # The odometry's pose in the map's frame (as it was when the registration's correction is zero).
        corrected = self.perception.corrected_pose(x, y, z, yaw)
        if corrected != (x, y, z, yaw):
            x, y, z, yaw = corrected
            rot = body_rotation_from_yaw_gravity(yaw, gravity)
        if self.planning.due(step):
            if self.planning.replan(self.perception.map1, x, y):
                tel.relaxed_plans += 1
            if self.planning.plan.found:
                tel.plans.append(self.planning.plan.path.copy())
        path = self.planning.path
        fsm = self.behaviour.fsm
        to_goal = self.planning.end_distance(x, y, fsm.state is State.FOLLOW_PATH, fsm.goal_radius)
        decided = self.behaviour.step(x, y, yaw, path, to_goal, self.perception)
        out = decided.fsm
        tel.unclassified += int(decided.unclassified)
        tel.detections.extend((x, y, cond.name) for _, cond, _ in out.transitions if cond.name.startswith("OBSTACLE"))
        velocity_xy = (rot @ proprio[SLICES["lin_vel"]])[:2]  # world frame, m/s
        driven = self.control.step(out, x, y, yaw, velocity_xy, path, self.planning.costmap, step)
        tel.recoveries += int(driven.backed_up)
        self.state, self.mode = out.state, out.mode
        self._record(x, y, driven.target, driven.command)
        self.step_count += 1
        action = driven.command.as_array().astype(np.float32)
        if self.action_kind == "joint":
            robot_state = unpack_proprio(proprio, time=self.step_count * self.control_dt)
            action = joint_action_from_targets(self.gait.targets(action, robot_state), self.joint_action_scale)
        if self.on_predict is not None:
            self.on_predict(self, observation)
        return action, state

    # ------------------------------------------------------------ internals
    def _record(self, x: float, y: float, target: np.ndarray | None, command: Command) -> None:
        t = self.telemetry
        t.positions.append((float(x), float(y)))
        t.states.append(int(self.state))
        t.targets.append((float(target[0]), float(target[1])) if target is not None else (math.nan, math.nan))
        t.commands.append((command.speed, command.turn, command.amplitude))

    # --------------------------------------------- the stages' state, for logging and plots
    @property
    def info(self) -> dict[str, Any]:
        """The expert's current state, mode and whether it has a path (for ``info``-like logging)."""
        return {"expert_state": self.state.name, "expert_mode": self.mode.name, "no_path": self.no_path}

    @property
    def mapper(self) -> Mapper:
        return self.perception.mapper

    @property
    def map1(self) -> OccupancyGrid:
        return self.perception.map1

    @property
    def map2(self) -> OccupancyGrid:
        return self.perception.map2

    @property
    def fsm_inputs(self) -> Any:
        """The last step's state-machine inputs (FsmInputs, the detection verdict included; None before a step)."""
        return self.behaviour.last_inputs

    @property
    def detection_window(self) -> np.ndarray | None:
        """(N, 2) world path points the last detection read (None: detection did not run this step)."""
        return self.behaviour.detector.window

    @property
    def last_points(self) -> np.ndarray | None:
        """The latest inserted point cloud (N, 3) world m."""
        return self.perception.last_points

    @property
    def plan(self) -> PlanResult | None:
        return self.planning.plan

    @property
    def costmap(self) -> Costmap | None:
        """The costmap the current plan was found on."""
        return self.planning.costmap

    @property
    def goal(self) -> np.ndarray:
        """The planner's current goal (2,) world m."""
        return self.planning.goal

    @property
    def final_goal(self) -> np.ndarray:
        """The goal past the finish line (2,) world m."""
        return self.planning.route.final_goal

    @property
    def no_path(self) -> bool:
        return self.planning.no_path

    @property
    def fsm(self) -> StateMachine:
        return self.behaviour.fsm

    @property
    def controller(self) -> Controller:
        return self.control.controller

    def plot_lap(self, path: str) -> None:
        """Top-down figure of the last lap: map 1 and map 2, cones, plans, trajectory by FSM state."""
        from awesomedog_gym.experts.visualise import plot_lap

        plot_lap(self, path)
