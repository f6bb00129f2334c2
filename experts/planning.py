"""The expert's planning stage: route goal -> costmap (map 1, inflated) -> Dijkstra path.

The expert knows the course's route (its centre line, the mission a navigation benchmark gives),
never its cones: :class:`RouteGoal` puts the planner's goal ``lookahead`` m ahead of the dog along
the route, and past the finish line at the end; a dog that gets to that final goal without
crossing the line (round the outside of the last corridor) is sent back through it before the
state machine may end the lap. :class:`Planning` replans on map 1 cropped around dog and goal,
retrying once with a smaller lethal radius when there is no path.
World frame: x east, y north, metres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from awesomedog_gym.experts.costmap import Costmap, build_costmap
from awesomedog_gym.experts.occupancy_grid import OccupancyGrid
from awesomedog_gym.experts.planner import PlanResult, plan_path
from awesomedog_gym.progress import CenterlineProgress
from awesomedog_gym.track import Track


@dataclass(frozen=True)
class RouteConfig:
    """Where the planner's goal lies along the route."""

    lookahead: float = 4.0
    """m along the route from the dog's projection on it to the planner's goal. The original had one
    goal past the finish; on a course that folds back on itself the shortest path to it leaves the
    cones' corridor. A carrot a few metres ahead keeps the path in the corridor the route follows and
    still ahead of what the camera has mapped (4 m: measured, see the expert-lap notes)."""
    goal_offset: float = 0.8
    """m past the finish line's middle, along its crossing direction, of the final goal: beyond the
    line by the state machine's 0.3 m goal radius plus the 0.5 m the pose drifts over the course's
    17 m at the README's 0.03 m/m odometry drift, so END comes after the line."""


class RouteGoal:
    """The route of one course (centre line, then the final goal) and the dog's progress along it.

    It also follows whether the dog crossed the finish line (:meth:`follow`, every control step): a
    dog that reaches the final goal without having crossed it (it came round the outside of the
    last corridor's cones) is sent back to the route ``lookahead`` m before the line
    (:meth:`approach_finish`), from where the carrot takes it through the line again.
    """

    def __init__(self, config: RouteConfig, track: Track) -> None:
        self.config = config
        self.finish = track.finish
        self.final_goal = track.finish_point + config.goal_offset * np.asarray(track.finish.direction)
        self.points = np.vstack([track.centerline, self.final_goal])  # (N, 2) world m
        self.progress = CenterlineProgress(self.points)
        self.approach_point = self._point_at(self.progress.project(np.asarray(track.finish_point)) - config.lookahead)
        self.reset()

    def reset(self) -> None:
        self.s: float | None = None  # m along the route of the dog's last projection (None: not yet)
        self.crossed = False  # whether the dog's pose crossed the finish line this lap
        self.approaching = False  # on the way back to the approach point (see approach_finish)
        self._last_xy: tuple[float, float] | None = None

    def follow(self, x: float, y: float, arrived_radius: float) -> None:
        """Note the dog's pose (x, y) (world m) of this control step: whether it crossed the finish
        line since the last one, and whether it reached the approach point (within
        ``arrived_radius`` m), which ends an approach."""
        if self._last_xy is not None and self.finish.crossed(self._last_xy, (x, y)):
            self.crossed = True
        self._last_xy = (x, y)
        if self.approaching and math.hypot(x - self.approach_point[0], y - self.approach_point[1]) <= arrived_radius:
            self.approaching = False

    def approach_finish(self) -> None:
        """Send the dog back to the approach point, ``lookahead`` m before the finish line along the
        route (it reached the final goal without crossing the line): the carrot is that point until
        the dog is there (:meth:`follow`)."""
        self.approaching = True

    def goal(self, x: float, y: float) -> np.ndarray:
        """The carrot ``lookahead`` m ahead of the dog's projection on the route (updates it), or
        the approach point while an approach lasts."""
        route = self.progress
        self.s = route.project(np.array([x, y]), self.s)
        if self.approaching:
            return self.approach_point.copy()
        return self._point_at(self.s + self.config.lookahead)

    def _point_at(self, s: float) -> np.ndarray:
        """The route's point (2,) at arc length ``s`` m (clamped to it; the final goal at its end)."""
        route = self.progress
        s_goal = min(max(s, 0.0), route.length)
        if s_goal >= route.length - 1e-9:
            return self.final_goal.copy()
        k = int(np.searchsorted(route.s0, s_goal, side="right") - 1)
        t = (s_goal - route.s0[k]) / route.seg_len[k]
        return route.start[k] + t * route.seg[k]

    def distance_to_final_goal(self, x: float, y: float) -> float:
        """m from (x, y) to the final goal."""
        return float(np.hypot(*(self.final_goal - (x, y))))


@dataclass(frozen=True)
class CostmapConfig:
    """costmap_2d's inflation of map 1 (stack.md section 3)."""

    inflation_radius: float = 0.5
    """m: inflated costs reach this far from a lethal cell (the original's 0.352 m with cost scaling 0
    gave a flat band that paths hugged, clipping cones in the 0.78 m corridors; 0.5 m reaches a
    corridor's middle, so the cheapest line runs down it)."""
    cost_scaling_factor: float = 2.0
    """1/m: costmap_2d's decay rate of the inflated cost beyond the inscribed radius (the original's 0
    gives the whole band one cost, no pull towards a corridor's middle)."""
    inscribed_radius: float | None = 0.25
    """m: cells this close to a lethal cell are lethal: half the dog's 0.38 m width with its legs
    out plus a cone's base radius. None: the original footprint's 0.1 m, with which paths squeezed
    between cones 0.375 m apart."""
    relaxed_inscribed_radius: float | None = 0.12
    """m: the retry when no path is found (move_base would clear its costmap): cones mapped from a
    drifting pose smear over a few cells and can close a 0.78 m corridor at the full radius; 0.12 m
    is about half the trunk's width. None: no retry."""


@dataclass(frozen=True)
class PlannerConfig:
    """When and where Dijkstra runs."""

    plan_every: int = 10
    """Control steps between replans (10 = 5 Hz at 50 Hz control: the original planned at 5 Hz)."""
    allow_unknown: bool = True
    """Paths may cross unknown cells (navfn's default): the route ahead is unmapped until seen."""
    plan_margin: float | None = 1.5
    """m around the box of dog and goal that the costmap and Dijkstra cover; costs within the margin
    less one inflation radius (1 m) of the box are the whole map's, room for detours round a cone
    wall (None: the whole map; the window makes a replan several times cheaper)."""
    goal_snap_radius: float = 0.5
    """m searched for the nearest reachable cell when the goal's cell is blocked (the route's
    carrot may fall on a cone's lethal disc, 0.25 m): the inflation radius."""


@dataclass(frozen=True)
class PlanningConfig:
    """The planning stage: the route goal, the costmap and the planner."""

    route: RouteConfig = field(default_factory=RouteConfig)
    costmap: CostmapConfig = field(default_factory=CostmapConfig)
    planner: PlannerConfig = field(default_factory=PlannerConfig)


def planning_window(map1: OccupancyGrid, x: float, y: float, goal: np.ndarray, margin: float | None) -> OccupancyGrid:
    """``map1`` cropped to the box around the dog (x, y) and ``goal``, ``margin`` m wider (None: all of it)."""
    if margin is None:
        return map1
    gx, gy = goal
    return map1.crop(min(x, gx) - margin, min(y, gy) - margin, max(x, gx) + margin, max(y, gy) + margin)


class Planning:
    """Replans on map 1 to the route's carrot; holds the last plan and the costmap it was found on."""

    def __init__(self, config: PlanningConfig, track: Track) -> None:
        self.config = config
        self.route = RouteGoal(config.route, track)
        self.reset()

    def reset(self) -> None:
        self.route.reset()
        self.plan: PlanResult | None = None
        self.costmap: Costmap | None = None  # the costmap the current plan was found on
        self.goal = self.route.final_goal.copy()
        self.no_path = False

    def due(self, step: int) -> bool:
        """Whether control step ``step`` replans (no plan yet, or every ``plan_every`` steps)."""
        return self.plan is None or step % self.config.planner.plan_every == 0

    @property
    def path(self) -> np.ndarray | None:
        """The current plan's path (N, 2) world m, or None when there is none."""
        return self.plan.path if (self.plan is not None and self.plan.found) else None

    def end_distance(self, x: float, y: float, following_path: bool, goal_radius: float) -> float:
        """The distance (m) from the dog at (x, y) to the final goal, as the state machine's END test
        (within ``goal_radius`` m, while ``following_path``) is to read it: infinite while the dog is
        sent back to cross the finish line, which it reached the final goal without crossing
        (:class:`RouteGoal`). Called once per control step (it follows the crossings)."""
        route = self.route
        route.follow(x, y, goal_radius)
        distance = route.distance_to_final_goal(x, y)
        if following_path and distance <= goal_radius and not route.crossed:
            route.approach_finish()
        return math.inf if route.approaching else distance

    def replan(self, map1: OccupancyGrid, x: float, y: float) -> bool:
        """Plan from (x, y) to the route carrot; with no path, retry once with the lethal radius
        relaxed. Both failing is reported as no path (``no_path``). Returns whether the plan was
        found only with the relaxed radius."""
        self.goal = self.route.goal(x, y)
        c, p = self.config.costmap, self.config.planner
        window = planning_window(map1, x, y, self.goal, p.plan_margin)
        radii = [c.inscribed_radius]
        if c.relaxed_inscribed_radius is not None:
            radii.append(c.relaxed_inscribed_radius)
        relaxed = False
        for k, radius in enumerate(radii):
            costmap = build_costmap(
                window, inflation_radius=c.inflation_radius, cost_scaling_factor=c.cost_scaling_factor, inscribed_radius=radius
            )
            try:
                self.plan = plan_path(
                    costmap, (x, y), self.goal, allow_unknown=p.allow_unknown, goal_snap_radius=p.goal_snap_radius
                )
            except ValueError as exc:  # the dog (by its drifting odometry) left the map
                self.plan = PlanResult(False, np.zeros((0, 2)), float("inf"), str(exc))
            if self.plan.found:
                self.costmap = costmap
                relaxed = k > 0
                break
        self.no_path = not self.plan.found
        return relaxed
