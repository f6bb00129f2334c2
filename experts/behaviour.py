"""The expert's behaviour stage: obstacle detection on map 2, the climb exit test and the state machine.

Each step :class:`Behaviour` turns the pose, the plan and the maps into the state machine's inputs
(an obstacle ahead and its kind, whether a climb is over) and steps the machine; the controller
mode it names drives the control stage. World frame: x east, y north, metres; yaw rad, CCW.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from awesomedog_gym.experts.detection import (
    ORIGINAL_WINDOW_POINTS,
    ObstacleKind,
    classify_obstacle,
    height_profile,
    original_obstacle_ahead,
)
from awesomedog_gym.experts.occupancy_grid import OCCUPIED, OccupancyGrid
from awesomedog_gym.experts.path_arc import arc_lengths
from awesomedog_gym.experts.state_machine import FsmInputs, FsmOutput, State, StateMachine, StateMachineConfig

if TYPE_CHECKING:
    from awesomedog_gym.experts.perception import Perception


@dataclass(frozen=True)
class DetectorConfig:
    """Where on the path the original's occupancy rule looks."""

    offset: float = 0.3
    """m of the path skipped before the original's 10 detection points (about 0.5 m of path). The
    original started at the body centre; our dog's front feet are 0.25 m ahead of it, so from the
    centre the rule fired after they had reached a riser."""
    region: tuple[float, float, float, float] | None = None
    """(x_min, x_max, y_min, y_max) m: detect only inside this box (the original ran detection in its
    course's obstacle corridor alone); None: everywhere."""


@dataclass(frozen=True)
class ClimbExitConfig:
    """When a climbing state (UPSTAIR, SLOPE) ends before the state machine's distance bound."""

    clear_ahead: float | None = 0.4
    """m: the climb ends once map 2 is clear from ``rear_reach`` behind the trunk centre to this far
    ahead, along the heading and along the path: the trunk's front end (0.25 m ahead of its centre)
    plus three map cells for the front feet's stride. None: the state machine's distance rule alone."""
    min_climb: float = 0.8
    """m: the least climb before the clear test may end it: detection fires about 0.55 m before the
    obstacle, so by 0.8 m the hips (0.175 m from the centre) are over its edge; the clear strip in
    front of an obstacle not yet reached must not end the climb."""
    rear_reach: float = 0.35
    """m behind the trunk centre that must be clear too: the trunk's rear end (0.25 m) plus two map
    cells, so the rear feet are off the obstacle before the climbing gait stops."""


@dataclass(frozen=True)
class BehaviourConfig:
    """The behaviour stage: the detector, the climb exit test and the state machine."""

    detector: DetectorConfig = field(default_factory=DetectorConfig)
    climb_exit: ClimbExitConfig = field(default_factory=ClimbExitConfig)
    state_machine: StateMachineConfig = field(default_factory=StateMachineConfig)


def path_ahead(path: np.ndarray, offset: float) -> np.ndarray:
    """The path (N, 2) without its first ``offset`` metres."""
    if offset <= 0 or len(path) < 2:
        return path
    return path[int(np.searchsorted(arc_lengths(path), offset)) :]  # the first point at least ``offset`` m along (arc grows)


@dataclass
class Detection:
    """One step's detection: ``ahead`` (the original's rule fired), ``kind`` (what the height profile
    calls it, ``NONE`` when not asked) and ``unclassified`` (a fresh profile named nothing: climbed
    as a STEP)."""

    ahead: bool = False
    kind: ObstacleKind = ObstacleKind.NONE
    unclassified: bool = False


class ObstacleDetector:
    """The original's occupancy rule on map 2 triggers; with ``classify`` the height profile of the
    latest point cloud along the path names the kind (once per inserted frame)."""

    def __init__(self, config: DetectorConfig, classify: bool) -> None:
        self.config = config
        self.classify = classify
        self.reset()

    def reset(self) -> None:
        self._kind = ObstacleKind.NONE
        self._kind_frame = -1
        self.window: np.ndarray | None = None  # the path points the last look read (None: it did not run)

    def enabled(self, x: float, y: float) -> bool:
        """Whether detection runs at (x, y) (inside ``region``)."""
        r = self.config.region
        return r is None or (r[0] <= x <= r[1] and r[2] <= y <= r[3])

    def look(self, path: np.ndarray, perception: "Perception") -> Detection:
        """The rule on map 2 along ``path`` past ``offset``; its kind when it fires and ``classify``."""
        self.window = path_ahead(path, self.config.offset)[:ORIGINAL_WINDOW_POINTS]
        out = Detection(ahead=original_obstacle_ahead(perception.map2, self.window))
        if self.classify and out.ahead:
            out.kind, out.unclassified = self._classify(path, perception)
        return out

    def _classify(self, path: np.ndarray, perception: "Perception") -> tuple[ObstacleKind, bool]:
        """The obstacle kind along the path from the latest point cloud (cached per frame)."""
        if self._kind_frame == perception.frames_inserted:
            return self._kind, False
        self._kind_frame = perception.frames_inserted
        points = perception.last_points
        if points is None or len(points) == 0:
            self._kind = ObstacleKind.NONE
        else:
            s, zprof = height_profile(points, path)
            self._kind = classify_obstacle(s, zprof)
        if self._kind is ObstacleKind.NONE:
            # The original's rule saw something the profile cannot name (it may lie beyond the
            # latest frame): climb it as a step, the mode that also gets over a slope.
            self._kind = ObstacleKind.STEP
            return self._kind, True
        return self._kind, False


def climb_over(
    config: ClimbExitConfig, fsm: StateMachine, map2: OccupancyGrid, x: float, y: float, yaw: float, path: np.ndarray | None
) -> bool | None:
    """Whether the climbing state ``fsm`` is in may end: map 2 clear under the dog (``rear_reach``
    behind the trunk centre) to ``clear_ahead`` ahead, after at least ``min_climb`` m; True at the
    state machine's distance bound (its upstair/slope distance). None: the distance rule alone."""
    if config.clear_ahead is None:
        return None
    travelled = fsm.distance_in_state(FsmInputs(x=x, y=y, yaw=yaw))
    limit = fsm.upstair_distance if fsm.state is State.UPSTAIR else fsm.slope_distance
    if travelled >= limit:
        return True
    if travelled < config.min_climb:
        return False
    h = np.array([math.cos(yaw), math.sin(yaw)])
    s = np.arange(-config.rear_reach, config.clear_ahead + 1e-9, map2.resolution)
    pts = np.array([x, y]) + s[:, None] * h
    if path is not None and len(path):
        arc = arc_lengths(path)
        pts = np.vstack([pts, path[arc <= config.clear_ahead]])
    return bool(np.all(map2.value_at(pts[:, 0], pts[:, 1]) != OCCUPIED))


@dataclass
class BehaviourStep:
    """One step's decision: the state machine's output and whether a detection went unclassified."""

    fsm: FsmOutput
    unclassified: bool = False


class Behaviour:
    """Detection, the climb exit test and the state machine of one course (``initial_yaw``: the spawn's, rad)."""

    def __init__(self, config: BehaviourConfig, initial_yaw: float) -> None:
        self.config = config
        self.fsm = StateMachine(config.state_machine, initial_yaw=initial_yaw)
        self.detector = ObstacleDetector(config.detector, classify=config.state_machine.detection == "classify")
        self.last_inputs: FsmInputs | None = None

    def reset(self) -> None:
        self.fsm.reset()
        self.detector.reset()
        self.last_inputs: FsmInputs | None = None

    def step(
        self, x: float, y: float, yaw: float, path: np.ndarray | None, distance_to_goal: float, perception: "Perception"
    ) -> BehaviourStep:
        """Step the state machine at pose (x, y, yaw) with the current ``path`` (None: no plan)."""
        inputs = FsmInputs(
            x=x, y=y, yaw=yaw, path=path, distance_to_goal=distance_to_goal, detection_enabled=self.detector.enabled(x, y)
        )
        self.last_inputs = inputs  # what the state machine was given this step (a recorder reads it)
        self.detector.window = None
        unclassified = False
        if path is not None and inputs.detection_enabled:
            seen = self.detector.look(path, perception)
            inputs.obstacle_ahead, inputs.obstacle_kind, unclassified = seen.ahead, seen.kind, seen.unclassified
        if self.fsm.state in (State.UPSTAIR, State.SLOPE):
            inputs.past_obstacle = climb_over(self.config.climb_exit, self.fsm, perception.map2, x, y, yaw, path)
        return BehaviourStep(self.fsm.step(inputs), unclassified)
