"""The expert's stages one by one: perception, planning (route goal, relaxed retry), behaviour
(detection, climb exit) and control (bend and narrow limits, slew, stuck recovery, climb steering)."""

import math
from types import SimpleNamespace

import numpy as np
import pytest

from awesomedog_gym.control import Command
from awesomedog_gym.experts.behaviour import ClimbExitConfig, DetectorConfig, ObstacleDetector, climb_over, path_ahead
from awesomedog_gym.experts.control_stage import (
    ClimbSteeringConfig,
    Control,
    ControlConfig,
    Slew,
    SlewConfig,
    SpeedLimitConfig,
    StuckRecovery,
    StuckRecoveryConfig,
    braking_corner_limit,
    corner_speed_limit,
    heading_spread,
    narrow_ahead,
    speed_limit,
)
from awesomedog_gym.experts.costmap import build_costmap
from awesomedog_gym.experts.detection import ObstacleKind
from awesomedog_gym.experts.occupancy_grid import OCCUPIED, OccupancyGrid
from awesomedog_gym.experts.perception import Perception, PerceptionConfig
from awesomedog_gym.experts.planning import CostmapConfig, Planning, PlanningConfig, planning_window
from awesomedog_gym.experts.pointcloud import CameraMount
from awesomedog_gym.experts.state_machine import FsmOutput, Mode, State, StateMachine
from awesomedog_gym.sensors import CameraIntrinsics
from awesomedog_gym.track import Bounds, FinishLine, Pose2D, Track

DT = 0.02  # the 50 Hz control period
NORTH = math.pi / 2


def free_grid(x0=-5.0, y0=-5.0, size_m=10.0, res=0.05) -> OccupancyGrid:
    n = int(round(size_m / res))
    grid = OccupancyGrid(res, n, n, (x0, y0))
    grid.data[:] = 0
    return grid


def occupy(grid: OccupancyGrid, x0, x1, y0, y1) -> None:
    xs, ys = np.meshgrid(np.arange(x0, x1 + 1e-9, grid.resolution / 2), np.arange(y0, y1 + 1e-9, grid.resolution / 2))
    cols, rows = grid.world_to_cell(xs.ravel(), ys.ravel())
    grid.grid[rows, cols] = OCCUPIED


def corridor_track() -> Track:
    """A straight route north from the origin to a finish line at y = 8 m."""
    return Track(
        name="corridor",
        cones=np.zeros((0, 3)),
        boxes=(),
        ramps=(),
        spawn=Pose2D(0.0, 0.0, NORTH),
        finish=FinishLine.northward(-1.0, 1.0, 8.0),
        bounds=Bounds(-5.0, 5.0, -5.0, 10.0),
        centerline=np.array([[0.0, 0.0], [0.0, 8.0]]),
    )


# ------------------------------------------------------------------ perception
def test_perception_maps_a_wall_ahead_at_its_rate_and_resets():
    config = PerceptionConfig()
    intrinsics = CameraIntrinsics.from_fovy(*config.depth_size, 90.0, 10.0)
    perception = Perception(config, intrinsics, CameraMount(), (-3.0, -3.0, 3.0, 3.0))
    assert [perception.due(k) for k in (0, 5, 10, 20)] == [True, False, True, True]
    depth = np.full(config.depth_size[::-1], 1.2, dtype=np.float32)  # a wall facing the camera, 1.2 m ahead
    perception.observe(depth, np.array([0.0, 0.0, 0.285]), np.eye(3))  # the trunk at the origin, facing +x
    assert perception.frames_inserted == 1 and perception.last_points.shape[1] == 3
    occupied = perception.map1.data.reshape(perception.map1.height, perception.map1.width) == OCCUPIED
    rows, cols = np.nonzero(occupied)
    xs, _ = perception.map1.cell_to_world(cols, rows)
    assert len(xs) > 10 and xs.min() > 1.0 and xs.max() < 1.7  # the wall, none of it behind the camera
    assert np.count_nonzero(perception.map2.data == OCCUPIED) >= len(xs)  # map 2's band holds map 1's
    perception.reset()
    assert np.all(perception.map1.data == -1) and perception.last_points is None


# -------------------------------------------------------------------- planning
def test_route_goal_is_a_carrot_ahead_then_the_goal_past_the_finish():
    track = corridor_track()
    planning = Planning(PlanningConfig(), track)
    route = planning.route
    np.testing.assert_allclose(route.final_goal, (0.0, 8.8))  # 0.8 m past the finish line's middle
    np.testing.assert_allclose(route.goal(0.3, 1.0), (0.0, 5.0))  # 4 m on along the route from y = 1
    np.testing.assert_allclose(route.goal(0.0, 6.0), (0.0, 6.5))  # the projection moves 1.5 m a call at most
    route.reset()
    np.testing.assert_allclose(route.goal(0.0, 6.0), (0.0, 8.8))  # within 4 m of the end: the final goal
    assert route.distance_to_final_goal(0.0, 6.0) == pytest.approx(2.8)


def test_end_waits_for_the_finish_line_a_dog_at_the_goal_from_outside_goes_back_through_it():
    """The final goal (0, 8.8) reached along the route, across the line at y = 8: END may come. Reached
    from the side (round the last corridor's cones): the END test reads infinity and the carrot is the
    route 4 m before the line until the dog is there; then through the line, END may come."""
    planning = Planning(PlanningConfig(), corridor_track())
    for y in (7.5, 7.9, 8.1, 8.6):
        to_goal = planning.end_distance(0.0, y, True, 0.3)
    assert planning.route.crossed and to_goal == pytest.approx(0.2)

    planning = Planning(PlanningConfig(), corridor_track())
    route = planning.route
    for x in (2.0, 1.0, 0.1):
        to_goal = planning.end_distance(x, 8.8, True, 0.3)
    assert to_goal == math.inf and route.approaching and not route.crossed
    np.testing.assert_allclose(route.goal(0.1, 8.8), (0.0, 4.0))
    assert planning.end_distance(0.05, 4.1, True, 0.3) == pytest.approx(math.hypot(0.05, 4.7))  # there: approach over
    assert not route.approaching
    for y in (6.0, 7.9, 8.1):
        planning.end_distance(0.0, y, True, 0.3)
    assert route.crossed and planning.end_distance(0.0, 8.7, True, 0.3) == pytest.approx(0.1)

    planning = Planning(PlanningConfig(), corridor_track())  # not following the path (a climb): as before
    assert planning.end_distance(0.1, 8.8, False, 0.3) == pytest.approx(0.1) and not planning.route.approaching
    planning.reset()
    assert not planning.route.crossed and planning.route._last_xy is None


def test_replan_finds_a_path_and_replans_at_its_rate():
    planning = Planning(PlanningConfig(), corridor_track())
    assert planning.due(3) and planning.path is None  # no plan yet: any step plans
    assert planning.replan(free_grid(), 0.0, 0.0) is False
    assert planning.plan.found and not planning.no_path and planning.costmap is not None
    path = planning.path
    assert np.hypot(*path[0]) < 0.1 and np.hypot(*(path[-1] - (0.0, 4.0))) < 0.1
    assert [planning.due(k) for k in (3, 10, 15, 20)] == [False, True, False, True]
    window = planning_window(free_grid(size_m=15.0), 0.0, 0.0, np.array([0.0, 4.0]), 1.5)
    assert window.origin == pytest.approx((-1.5, -1.5)) and window.height * window.resolution == pytest.approx(7.05)


def test_a_gap_too_narrow_for_the_full_radius_is_planned_through_with_the_relaxed_one():
    """A wall across the corridor with a 0.35 m gap: closed at the 0.25 m inscribed radius, open at 0.12 m."""
    grid = free_grid()
    occupy(grid, -5.0, -0.2, 2.0, 2.1)
    occupy(grid, 0.2, 4.9, 2.0, 2.1)
    planning = Planning(PlanningConfig(), corridor_track())
    assert planning.replan(grid, 0.0, 0.0) is True and planning.plan.found
    assert np.all(np.abs(planning.path[np.abs(planning.path[:, 1] - 2.05) < 0.1, 0]) < 0.1)  # through the gap
    strict = Planning(PlanningConfig(costmap=CostmapConfig(relaxed_inscribed_radius=None)), corridor_track())
    assert strict.replan(grid, 0.0, 0.0) is False
    assert strict.no_path and strict.path is None and strict.costmap is None


# ------------------------------------------------------------------- behaviour
STRAIGHT_EAST = np.column_stack([0.05 * np.arange(60), np.zeros(60)])


def test_detector_fires_on_map2_past_its_offset_and_classifies_once_per_frame():
    assert path_ahead(STRAIGHT_EAST, 0.3)[0, 0] == pytest.approx(0.3)
    map2 = free_grid()
    occupy(map2, 0.45, 1.2, -0.3, 0.3)  # something 0.45 m ahead
    seen = SimpleNamespace(map2=map2, last_points=None, frames_inserted=1)
    near = ObstacleDetector(DetectorConfig(offset=0.0), classify=False).look(STRAIGHT_EAST, seen)
    assert not near.ahead  # from the body centre its 10 points (0.5 m) end before the obstacle
    detector = ObstacleDetector(DetectorConfig(offset=0.3), classify=True)
    first = detector.look(STRAIGHT_EAST, seen)
    assert first.ahead and first.kind is ObstacleKind.STEP and first.unclassified  # no cloud to classify: a step
    again = detector.look(STRAIGHT_EAST, seen)
    assert again.kind is ObstacleKind.STEP and not again.unclassified  # the same frame: the cached kind
    seen.frames_inserted = 2
    assert detector.look(STRAIGHT_EAST, seen).unclassified
    boxed = ObstacleDetector(DetectorConfig(region=(0.0, 5.0, -1.0, 1.0)), classify=True)
    assert boxed.enabled(1.0, 0.5) and not boxed.enabled(1.0, 1.5) and not boxed.enabled(-0.1, 0.0)


def test_climb_ends_when_map2_is_clear_under_and_ahead_after_the_least_climb():
    config = ClimbExitConfig()
    fsm = StateMachine()  # the expert's: UPSTAIR lasts at most 2.0 m
    fsm.force(State.UPSTAIR, 0.0, 0.0, 0.0)
    clear, blocked = free_grid(), free_grid()
    occupy(blocked, 1.25, 1.3, -0.5, 0.5)  # an edge 0.3 m ahead of x = 1.0
    assert climb_over(config, fsm, clear, 0.5, 0.0, 0.0, None) is False  # under min_climb: not yet
    assert climb_over(config, fsm, clear, 1.0, 0.0, 0.0, STRAIGHT_EAST + (1.0, 0.0)) is True
    assert climb_over(config, fsm, blocked, 1.0, 0.0, 0.0, None) is False
    assert climb_over(config, fsm, blocked, 0.9, 0.0, math.pi, None) is False  # facing west: the edge under the rear feet
    assert climb_over(config, fsm, blocked, 2.0, 0.0, 0.0, None) is True  # the state machine's bound
    assert climb_over(ClimbExitConfig(clear_ahead=None), fsm, clear, 1.0, 0.0, 0.0, None) is None


# --------------------------------------------------------------------- control
def bend_path(angle: float, corner_at: float = 0.5) -> np.ndarray:
    """East for ``corner_at`` m, then on at ``angle`` rad (CCW), points 0.05 m apart."""
    a = np.column_stack([np.arange(0.0, corner_at + 1e-9, 0.05), np.zeros(int(round(corner_at / 0.05)) + 1)])
    s = np.arange(0.05, 2.0, 0.05)
    return np.vstack([a, a[-1] + s[:, None] * (math.cos(angle), math.sin(angle))])


def test_corner_speed_limit_follows_the_bend_ahead():
    config = SpeedLimitConfig(corner_speed=(0.2, 0.7))  # full limit at 60 degrees over the next 1 m
    assert corner_speed_limit(config, bend_path(0.0), 0.0, 0.0) == pytest.approx(0.7)
    assert corner_speed_limit(config, bend_path(math.pi / 2), 0.0, 0.0) == pytest.approx(0.2)
    assert corner_speed_limit(config, bend_path(math.pi / 6), 0.0, 0.0) == pytest.approx(0.45)
    assert corner_speed_limit(config, bend_path(math.pi / 2, corner_at=1.5), 0.0, 0.0) == pytest.approx(0.7)  # beyond 1 m
    off = SpeedLimitConfig(corner_speed=None)
    assert speed_limit(off, bend_path(math.pi / 2), 0.0, 0.0, None, 2.0) == math.inf


def test_braking_corner_limit_lets_the_dog_run_up_to_a_bend_and_brake():
    config = SpeedLimitConfig(corner_speed=(0.2, 0.7), braking=1.0, bend_window=0.5)
    corner = bend_path(math.pi / 2, corner_at=1.5)  # a right angle 1.5 m on
    # The first window that holds two of the corner's segments starts 0.45 m before it, at 1.05 m.
    assert braking_corner_limit(config, corner, 0.0, 0.0) == pytest.approx(0.7)  # beyond reach
    old = SpeedLimitConfig(corner_speed=(0.2, 0.7))
    assert corner_speed_limit(old, corner, 0.6, 0.0) == pytest.approx(0.2)  # the old rule crawls from 1 m off
    assert braking_corner_limit(config, corner, 0.6, 0.0) == pytest.approx(0.7)  # 0.45 m to brake: time enough
    assert braking_corner_limit(config, corner, 0.95, 0.0) == pytest.approx(math.sqrt(0.2**2 + 2 * 1.0 * 0.1))
    assert braking_corner_limit(config, corner, 1.45, 0.0) == pytest.approx(0.2)  # in the bend: its limit
    slow = SpeedLimitConfig(corner_speed=(0.2, 0.7), braking=0.25, bend_window=0.5)
    assert braking_corner_limit(slow, corner, 0.6, 0.0) == pytest.approx(math.sqrt(0.2**2 + 2 * 0.25 * 0.45))
    assert braking_corner_limit(config, bend_path(0.0), 0.0, 0.0) == pytest.approx(0.7)  # no bend
    coarse = np.array([[0.0, 0.0], [0.6, 0.0], [1.2, 0.0], [1.2, 0.6]])  # segments longer than the window
    assert braking_corner_limit(slow, coarse, 0.0, 0.0) == pytest.approx(0.7)  # no window holds a bend
    assert speed_limit(config, corner, 0.95, 0.0, None, 2.0) == braking_corner_limit(config, corner, 0.95, 0.0)
    assert speed_limit(old, corner, 0.95, 0.0, None, 2.0) == corner_speed_limit(old, corner, 0.95, 0.0)


@pytest.mark.parametrize("field, value", [("braking", 0.0), ("braking", -1.0), ("braking", math.inf), ("bend_window", 0.0)])
def test_speed_limit_config_refuses_a_bad_braking_rate_or_window(field, value):
    with pytest.raises(ValueError, match=field):
        SpeedLimitConfig(**{field: value})


def test_narrow_passage_check_looks_along_the_path_ahead_only():
    """An obstacle 0.3 m beside the path 3 m ahead is not narrow yet, within the next 1 m it is."""
    config = SpeedLimitConfig(corner_speed=None, narrow_speed=(0.25, 0.4))
    grid = OccupancyGrid(0.05, 100, 40, (0.0, -1.0))
    grid.data[:] = 0
    col, row = grid.world_to_cell(3.0, 0.3)
    grid.grid[row, col] = OCCUPIED
    path = np.column_stack([np.linspace(0.0, 4.5, 91), np.zeros(91)])
    assert not narrow_ahead(config, path, 0.0, 0.0, None, 2.0)  # no costmap yet
    costmap = build_costmap(grid, inflation_radius=0.5, cost_scaling_factor=2.0, inscribed_radius=0.25)
    assert not narrow_ahead(config, path, 0.0, 0.0, costmap, 2.0)  # 3 m ahead: beyond the 1 m window
    assert narrow_ahead(config, path, 2.5, 0.05, costmap, 2.0)  # from x 2.5 the window reaches the obstacle
    assert not narrow_ahead(config, path, 3.5, 0.0, costmap, 2.0)  # passed: behind the dog
    assert speed_limit(config, path, 2.5, 0.05, costmap, 2.0) == 0.25
    assert speed_limit(config, path, 0.0, 0.0, costmap, 2.0) == math.inf


def test_climb_exit_brake_lifts_the_speed_slew_on_the_first_step_after_a_climb_only():
    def slewed(config: SlewConfig, last_mode: Mode) -> float:
        slew = Slew(config, DT)
        slew.last = Command(1.0, 0.0, 1.4)
        return slew.apply(Command(0.35, 0.0, 1.0), last_mode).speed

    off, on = SlewConfig(), SlewConfig(climb_exit_brake=True)
    step = off.rates[0] * DT  # the most the speed may fall in one 50 Hz control step
    assert slewed(off, Mode.UPSTAIR_FORWARD) == pytest.approx(1.0 - step)
    assert slewed(on, Mode.UPSTAIR_FORWARD) == pytest.approx(0.35)
    assert slewed(on, Mode.SLOPE) == pytest.approx(0.35)
    assert slewed(on, Mode.DEFAULT) == pytest.approx(1.0 - step)  # braking on the path stays slewed


def test_slew_limits_the_turn_and_remembers_what_it_sent():
    slew = Slew(SlewConfig(), DT)
    turns = [slew.apply(Command(0.0, 6.0, 1.0), Mode.DEFAULT).turn for _ in range(25)]
    assert turns[0] == pytest.approx(15.0 * DT) and turns[-1] == pytest.approx(6.0)  # 0.3 a step, then held at 6
    assert slew.last.turn == pytest.approx(6.0)
    free = Slew(SlewConfig(rates=None), DT)
    assert free.apply(Command(1.0, -6.0, 1.2), Mode.DEFAULT) == Command(1.0, -6.0, 1.2) == free.last


def test_stuck_recovery_backs_up_after_stuck_time_without_progress():
    config = StuckRecoveryConfig()
    stuck = StuckRecovery(config, DT)
    forward = Command(0.5, 0.0, 1.0)
    began = [stuck.check(0.0, 0.0, forward, k)[1] for k in range(101)]
    assert began.index(True) == 100 and sum(began) == 1  # 2.0 s of forward commands at 50 Hz
    backing = [stuck.check(0.0, 0.0, forward, 101 + k)[0] for k in range(50)]
    assert all(c == Command(-0.5, 0.0, 1.0) for c in backing)  # 1.0 s back at half speed
    assert stuck.check(0.0, 0.0, forward, 151) == (forward, False)
    moving = StuckRecovery(config, DT)
    assert not any(moving.check(0.01 * k, 0.0, forward, k)[1] for k in range(300))  # 0.5 m/s: never stuck
    off = StuckRecovery(StuckRecoveryConfig(stuck_time=0.0), DT)
    assert not any(off.check(0.0, 0.0, forward, k)[1] for k in range(300))


def test_stuck_recovery_backs_up_when_turning_on_the_spot_does_not_turn():
    config = StuckRecoveryConfig()
    spin, creep = Command(0.0, 6.0, 1.0), Command(0.2, 5.9, 1.0)  # a held dog's commands take turns (train-hard 34)
    held = StuckRecovery(config, DT)
    began = [held.check(0.0, 0.0, spin if k % 2 else creep, k, yaw=2.6 + 0.02 * (-1) ** k)[1] for k in range(101)]
    assert began.index(True) == 100 and sum(began) == 1  # 2.0 s without 0.2 rad of turning nor 5 cm of travel
    assert held.check(0.0, 0.0, spin, 101, yaw=2.6)[0] == Command(-0.5, 0.0, 1.0)  # then backs up
    turning = StuckRecovery(config, DT)
    yaws = [math.remainder(3.0 + 0.012 * k, math.tau) for k in range(300)]  # 0.6 rad/s through the +-pi seam
    assert not any(turning.check(0.0, 0.0, spin, k, yaw=yaws[k])[1] for k in range(300))
    gentle = StuckRecovery(config, DT)  # turns under spin_turn on the spot do not count (the set-yaw law's last degrees)
    assert not any(gentle.check(0.0, 0.0, Command(0.0, 2.0, 1.0), k, yaw=0.0)[1] for k in range(300))
    no_yaw = StuckRecovery(config, DT)  # without a heading only driving counts, as before
    assert not any(no_yaw.check(0.0, 0.0, spin, k)[1] for k in range(300))


def test_control_turns_on_the_spot_stops_without_target_and_steers_climbs():
    unslewed = ControlConfig(slew=SlewConfig(rates=None))
    control = Control(unslewed, DT, 2.0)
    turn = control.step(
        FsmOutput(State.SET_YAW, Mode.COUNTERCLOCKWISE_TURN, target_yaw=1.0), 0, 0, 0.0, np.zeros(2), None, None, 0
    )
    assert turn.command == Command(0.0, -6.0, 1.0) and turn.target is None  # CCW: negative turn
    stop = control.step(FsmOutput(State.FOLLOW_PATH, Mode.DEFAULT), 0, 0, 0.0, np.zeros(2), None, None, 1)
    assert stop.command == Command(0.0, 0.0, 1.0)
    left = np.column_stack([np.zeros(40), 0.05 * np.arange(40)])  # the path goes north, the dog faces east
    climb = FsmOutput(State.UPSTAIR, Mode.UPSTAIR_FORWARD)
    steered = control.step(climb, 0, 0, 0.0, np.zeros(2), left, None, 2)
    assert steered.command == Command(1.0, -6.0, 1.4) and steered.target is not None  # the gait's full turn
    capped = Control(ControlConfig(slew=SlewConfig(rates=None), climb_steering=ClimbSteeringConfig(max_turn=2.0)), DT, 2.0)
    assert capped.step(climb, 0, 0, 0.0, np.zeros(2), left, None, 0).command == Command(1.0, -2.0, 1.4)  # at the cap
    straight = Control(ControlConfig(slew=SlewConfig(rates=None), climb_steering=ClimbSteeringConfig(enabled=False)), DT, 2.0)
    assert straight.step(climb, 0, 0, 0.0, np.zeros(2), left, None, 0).command == Command(1.0, 0.0, 1.4)
    follow = control.step(FsmOutput(State.FOLLOW_PATH, Mode.DEFAULT), 0, 0, NORTH, np.zeros(2), left, None, 3)
    law = unslewed.controller
    assert (
        law.min_speed <= follow.command.speed <= law.max_speed and abs(follow.command.turn) < 1.0
    )  # on the path: the law's speed


def test_heading_spread_is_the_range_of_the_unwrapped_headings():
    """The bend limit's lean unwrap gives np.ptp(np.unwrap(...)) exactly, wraps and exact +-pi steps included."""
    rng = np.random.default_rng(5)
    for n in (2, 3, 5, 30):
        for _ in range(500):
            h = rng.uniform(-math.pi, math.pi, n)
            if rng.random() < 0.3:
                h[rng.integers(n)] = math.pi
            assert heading_spread(h) == float(np.ptp(np.unwrap(h)))
    # A bend through the +-pi cut is a small spread, not a near full turn.
    assert heading_spread(np.array([3.0, -3.0])) == pytest.approx(2 * math.pi - 6.0)


def test_the_tuned_law_turns_by_the_compressed_angle_its_docstring_gives():
    """The tuned law's theta is atan2(d sin a, cos a) for a target d m away at angle a (controller.py's
    module docstring): the turn at a waypoint 0.3 m ahead is a third of what the angle itself would give."""
    from awesomedog_gym.experts.controller import Controller, ControllerConfig

    law = Controller(ControllerConfig())
    for distance in (0.3, 0.6, 1.0):
        for angle in (0.05, 0.3, 0.6):
            target = (distance * math.cos(angle), distance * math.sin(angle))  # the dog at 0 heading east
            turn = law.track((0.0, 0.0), target, (1.0, 0.0)).turn
            theta = math.atan2(distance * math.sin(angle), math.cos(angle))
            assert turn == pytest.approx(max(-law.turn_gain * theta, -law.max_turn))
