"""State machine: every transition of the tables from a constructed situation, plus whole runs (the
original's machine, ``ORIGINAL_STATE_MACHINE``, unless a test names other settings)."""

import math

import numpy as np
import pytest

from awesomedog_gym.angles import wrap_angle
from awesomedog_gym.experts.detection import ObstacleKind
from awesomedog_gym.experts.state_machine import (
    ORIGINAL_STATE_MACHINE,
    TRANSITIONS,
    TRANSITIONS_FORWARD_CLIMB,
    Condition,
    FsmInputs,
    Mode,
    State,
    StateMachine,
)

NORTH = math.pi / 2
PATH_NORTH = np.column_stack([np.zeros(30), 0.05 * np.arange(30)])


def moved(dist, **kw):
    """Inputs at (0, dist) facing north with a northward path (entry pose is the origin)."""
    base = dict(x=0.0, y=dist, yaw=NORTH, path=PATH_NORTH + [0.0, dist])
    base.update(kw)
    return FsmInputs(**base)


# One situation per table entry: (state to force in, force kwargs, machine kwargs, inputs) -> condition is true.
SCENARIOS = {
    (State.SET_YAW, Condition.YAW_REACHED): (
        dict(next_state=State.UPSTAIR, target_yaw=NORTH + 0.03),
        {},
        moved(0.0),
    ),
    (State.INITIAL, Condition.INITIAL_DONE): ({}, {}, moved(0.35)),
    (State.FOLLOW_PATH, Condition.NEAR_GOAL): ({}, {}, moved(0.1, distance_to_goal=0.2)),
    (State.FOLLOW_PATH, Condition.OBSTACLE_STEP): ({}, {}, moved(1.0, obstacle_ahead=True)),
    (State.FOLLOW_PATH, Condition.OBSTACLE_SLOPE): (
        {},
        dict(detection="classify"),
        moved(1.0, obstacle_kind=ObstacleKind.SLOPE),
    ),
    (State.UPSTAIR, Condition.PAST_OBSTACLE): ({}, {}, moved(-1.05, yaw=-NORTH)),
    (State.DOWN_STAIR, Condition.DOWN_DONE): ({}, {}, moved(0.0, yaw=-NORTH)),
    (State.SLOPE, Condition.PAST_OBSTACLE): ({}, {}, moved(1.25)),
}


def run_entry(table_name, key):
    state, cond = key
    force_kw, sm_kw, inputs = SCENARIOS[key]
    sm = StateMachine(ORIGINAL_STATE_MACHINE, climb_backwards=(table_name == "original"), max_chain=1, **sm_kw)
    sm.force(state, 0.0, 0.0, NORTH, **force_kw)
    sm.approach_yaw = NORTH
    out = sm.step(inputs)
    return sm, out


SOUTH = -NORTH
S, C, M = State, Condition, Mode
# What each (state, condition) must lead to, written from the original stack's description (stack.md
# section 6, seed-awesomedog-report.txt section 3), not read from the tables under test:
# (table, state, condition) -> (new state, SET_YAW's pending state, SET_YAW's target yaw, controller mode).
# The scenarios put the dog at yaw NORTH on a northward path (UPSTAIR/DOWN_STAIR: facing SOUTH, climbing backwards).
EXPECTED = {
    # SET_YAW: once turned, on to the pending next_state (the scenario's: UPSTAIR, backwards in the original's machine)
    ("original", S.SET_YAW, C.YAW_REACHED): (S.UPSTAIR, None, None, M.UPSTAIR),
    # INITIAL: a short walk forward, then FOLLOW_PATH
    ("original", S.INITIAL, C.INITIAL_DONE): (S.FOLLOW_PATH, None, None, M.DEFAULT),
    # END near the goal: STOP
    ("original", S.FOLLOW_PATH, C.NEAR_GOAL): (S.END, None, None, M.STOP),
    # step detected: SET_YAW facing away from it (heading + pi), then UPSTAIR
    ("original", S.FOLLOW_PATH, C.OBSTACLE_STEP): (S.SET_YAW, S.UPSTAIR, SOUTH, None),
    # slope detected: SLOPE, forward with the raised amplitude
    ("original", S.FOLLOW_PATH, C.OBSTACLE_SLOPE): (S.SLOPE, None, None, M.SLOPE),
    # past the step: DOWN_STAIR
    ("original", S.UPSTAIR, C.PAST_OBSTACLE): (S.DOWN_STAIR, None, None, None),
    # DOWN_STAIR: SET_YAW back to the heading the dog approached with, then FOLLOW_PATH
    ("original", S.DOWN_STAIR, C.DOWN_DONE): (S.SET_YAW, S.FOLLOW_PATH, NORTH, None),
    # about 1.2 m of slope walked: back to FOLLOW_PATH
    ("original", S.SLOPE, C.PAST_OBSTACLE): (S.FOLLOW_PATH, None, None, M.DEFAULT),
    # climb_backwards=False (this project's addition, state_machine's docstring): the same machine, but the
    # step is climbed forwards (UPSTAIR_FORWARD), no turn-around and no DOWN_STAIR
    ("forward", S.SET_YAW, C.YAW_REACHED): (S.UPSTAIR, None, None, M.UPSTAIR_FORWARD),
    ("forward", S.INITIAL, C.INITIAL_DONE): (S.FOLLOW_PATH, None, None, M.DEFAULT),
    ("forward", S.FOLLOW_PATH, C.NEAR_GOAL): (S.END, None, None, M.STOP),
    ("forward", S.FOLLOW_PATH, C.OBSTACLE_STEP): (S.UPSTAIR, None, None, M.UPSTAIR_FORWARD),
    ("forward", S.FOLLOW_PATH, C.OBSTACLE_SLOPE): (S.SLOPE, None, None, M.SLOPE),
    ("forward", S.UPSTAIR, C.PAST_OBSTACLE): (S.FOLLOW_PATH, None, None, M.DEFAULT),
    ("forward", S.SLOPE, C.PAST_OBSTACLE): (S.FOLLOW_PATH, None, None, M.DEFAULT),
}
del S, C, M
TABLE_CASES = sorted(EXPECTED, key=lambda k: (k[0], k[1], k[2].value))


def test_the_tables_hold_exactly_the_expected_transitions():
    """An entry added to or dropped from a table fails here; what each entry does is checked below."""
    assert set(TRANSITIONS) == {(s, c) for t, s, c in EXPECTED if t == "original"}
    assert set(TRANSITIONS_FORWARD_CLIMB) == {(s, c) for t, s, c in EXPECTED if t == "forward"}
    assert set(TRANSITIONS) | set(TRANSITIONS_FORWARD_CLIMB) <= set(SCENARIOS)


@pytest.mark.parametrize("table_name,state,cond", TABLE_CASES, ids=[f"{t}:{s.name}+{c.name}" for t, s, c in TABLE_CASES])
def test_transition_from_table(table_name, state, cond):
    to, then, target_yaw, mode = EXPECTED[table_name, state, cond]
    sm, out = run_entry(table_name, (state, cond))
    assert out.state is to
    assert out.transitions == [(state, cond, to)]
    if to is State.SET_YAW:
        assert out.next_state is then
        assert wrap_angle(out.target_yaw - target_yaw) == pytest.approx(0.0, abs=1e-9)
        assert out.mode in (Mode.CLOCKWISE_TURN, Mode.COUNTERCLOCKWISE_TURN)  # turning on the spot
    if mode is not None:
        assert out.mode is mode


@pytest.mark.parametrize(
    "state,inputs",
    [
        (State.INITIAL, moved(0.2)),  # not far enough
        (State.FOLLOW_PATH, moved(1.0, distance_to_goal=0.5)),  # not near the goal, no obstacle
        (State.FOLLOW_PATH, moved(0.3, obstacle_ahead=True)),  # within the detection cooldown
        (State.FOLLOW_PATH, moved(1.0, obstacle_ahead=True, detection_enabled=False)),
        (State.UPSTAIR, moved(-0.9, yaw=-NORTH)),
        (State.SLOPE, moved(1.1)),
        (State.SLOPE, moved(2.0, past_obstacle=False)),  # explicit override wins over distance
    ],
)
def test_no_transition_when_condition_false(state, inputs):
    sm = StateMachine(ORIGINAL_STATE_MACHINE, max_chain=1)
    sm.force(state, 0.0, 0.0, NORTH)
    out = sm.step(inputs)
    assert out.state is state and out.transitions == []


def test_set_yaw_turn_direction_and_pending_state():
    sm = StateMachine(ORIGINAL_STATE_MACHINE)
    sm.force(State.SET_YAW, 0, 0, 0.0, next_state=State.FOLLOW_PATH, target_yaw=1.0)
    assert sm.step(FsmInputs(0, 0, 0.0)).mode is Mode.COUNTERCLOCKWISE_TURN
    sm.force(State.SET_YAW, 0, 0, 0.0, next_state=State.FOLLOW_PATH, target_yaw=-1.0)
    assert sm.step(FsmInputs(0, 0, 0.0)).mode is Mode.CLOCKWISE_TURN
    # across the +-pi seam: from 3.0 rad to -3.0 rad is a short counter-clockwise turn
    sm.force(State.SET_YAW, 0, 0, 3.0, next_state=State.FOLLOW_PATH, target_yaw=-3.0)
    assert sm.step(FsmInputs(0, 0, 3.0)).mode is Mode.COUNTERCLOCKWISE_TURN
    out = sm.step(FsmInputs(0, 0, -3.0 + 0.04))
    assert out.state is State.FOLLOW_PATH


def test_start_turns_to_initial_heading_then_initial():
    sm = StateMachine(ORIGINAL_STATE_MACHINE, initial_yaw=NORTH)
    out = sm.step(FsmInputs(0.0, 0.0, 0.0))
    assert out.state is State.SET_YAW and out.next_state is State.INITIAL
    assert out.target_yaw == pytest.approx(NORTH) and out.mode is Mode.COUNTERCLOCKWISE_TURN
    out = sm.step(FsmInputs(0.0, 0.0, NORTH - 0.01))
    assert out.state is State.INITIAL and out.mode is Mode.DEFAULT
    assert out.target_xy[1] > 0.3 and abs(out.target_xy[0]) < 1e-6  # straight ahead (north)


def drive(sm, poses, **kw):
    out = None
    for x, y, yaw in poses:
        out = sm.step(FsmInputs(x, y, yaw, path=PATH_NORTH + [x, y], **kw))
    return out


def test_original_run_step_then_slope_then_end():
    sm = StateMachine(ORIGINAL_STATE_MACHINE, detection="original")
    seen = []

    def step(x, y, yaw, **kw):
        out = sm.step(FsmInputs(x, y, yaw, path=PATH_NORTH + [x, y], **kw))
        seen.append(out.state)
        return out

    step(0, 0, NORTH)  # already facing north: SET_YAW -> INITIAL in one tick
    assert sm.state is State.INITIAL
    step(0, 0.4, NORTH)
    assert sm.state is State.FOLLOW_PATH
    step(0, 1.0, NORTH, obstacle_ahead=True)  # first detection: the step
    out = step(0, 1.0, NORTH, obstacle_ahead=True)
    assert out.state is State.SET_YAW and out.next_state is State.UPSTAIR
    assert out.target_yaw == pytest.approx(-NORTH)
    out = step(0, 1.0, -NORTH)
    assert out.state is State.UPSTAIR and out.mode is Mode.UPSTAIR
    out = step(0, 2.1, -NORTH)  # walked backwards past the step: DOWN_STAIR -> SET_YAW back (chained)
    assert out.state is State.SET_YAW and out.next_state is State.FOLLOW_PATH
    assert out.target_yaw == pytest.approx(NORTH)
    assert State.DOWN_STAIR in [t[2] for t in out.transitions]
    step(0, 2.1, NORTH)
    assert sm.state is State.FOLLOW_PATH
    out = step(0, 2.3, NORTH, obstacle_ahead=True)  # still on the step's top: cooldown
    assert out.state is State.FOLLOW_PATH
    out = step(0, 2.7, NORTH, obstacle_ahead=True)  # second detection: the slope
    assert out.state is State.SLOPE and out.mode is Mode.SLOPE
    step(0, 3.95, NORTH)
    assert sm.state is State.FOLLOW_PATH
    out = step(0, 5.0, NORTH, obstacle_ahead=True)  # third detection: the original had none, ignored
    assert out.state is State.FOLLOW_PATH
    out = step(0, 8.0, NORTH, distance_to_goal=0.2)
    assert out.state is State.END and out.mode is Mode.STOP


def test_forward_climb_has_no_turn_around():
    sm = StateMachine(ORIGINAL_STATE_MACHINE, climb_backwards=False)
    sm.force(State.FOLLOW_PATH, 0, 0, NORTH)
    out = drive(sm, [(0, 1.0, NORTH)], obstacle_ahead=True)
    assert out.state is State.UPSTAIR and out.mode is Mode.UPSTAIR_FORWARD
    out = drive(sm, [(0, 2.05, NORTH)])
    assert out.state is State.FOLLOW_PATH


@pytest.mark.parametrize(
    "kind,state",
    [
        (ObstacleKind.STEP, State.SET_YAW),
        (ObstacleKind.STAIR, State.SET_YAW),
        (ObstacleKind.SLOPE, State.SLOPE),
        (ObstacleKind.NONE, State.FOLLOW_PATH),
    ],
)
def test_classify_detection_maps_kinds(kind, state):
    sm = StateMachine(ORIGINAL_STATE_MACHINE, detection="classify", max_chain=1)
    sm.force(State.FOLLOW_PATH, 0, 0, NORTH)
    out = drive(sm, [(0, 1.0, NORTH)], obstacle_kind=kind, obstacle_ahead=True)
    assert out.state is state
    if state is State.SET_YAW:
        assert out.next_state is State.UPSTAIR


def test_follow_path_without_path_holds():
    sm = StateMachine(ORIGINAL_STATE_MACHINE)
    sm.force(State.FOLLOW_PATH, 0, 0, NORTH)
    out = sm.step(FsmInputs(0, 0.1, NORTH, path=None))
    assert out.state is State.FOLLOW_PATH and out.mode is Mode.STOP
    out = sm.step(FsmInputs(0, 0.1, NORTH, path=PATH_NORTH))
    assert out.mode is Mode.DEFAULT


def test_distance_in_state_counts_from_the_entry_point_or_takes_odometry():
    sm = StateMachine(ORIGINAL_STATE_MACHINE, climb_backwards=False)
    sm.force(State.SLOPE, 1.0, 2.0, NORTH)
    assert sm.distance_in_state(FsmInputs(4.0, 6.0, NORTH)) == pytest.approx(5.0)
    assert sm.distance_in_state(FsmInputs(4.0, 6.0, NORTH, travelled=0.7)) == pytest.approx(0.7)


def test_old_names_of_the_original_detection_still_work_with_a_warning():
    with pytest.warns(DeprecationWarning) as warned:
        sm = StateMachine(ORIGINAL_STATE_MACHINE, detection="seed", seed_sequence=(ObstacleKind.SLOPE,))
    messages = " ".join(str(w.message) for w in warned)
    assert "detection='seed' is deprecated" in messages and "seed_sequence=...) is deprecated" in messages
    assert sm.detection == "original" and sm.original_sequence == (ObstacleKind.SLOPE,)
    states = []
    for y, ahead in ((0.0, False), (0.4, False), (1.0, True), (1.0, True)):
        states.append(sm.step(FsmInputs(0.0, y, NORTH, path=PATH_NORTH + [0.0, y], obstacle_ahead=ahead)).state)
    assert states[1] is State.FOLLOW_PATH and states[-1] is State.SLOPE  # the first detection takes the given kind
    with pytest.raises(ValueError, match="detection must be 'original' or 'classify'"):
        StateMachine(ORIGINAL_STATE_MACHINE, detection="ours")


@pytest.mark.parametrize("error, reached", [(0.04, True), (-0.049, True), (0.06, False), (-0.2, False)])
def test_set_yaw_ends_within_the_originals_tolerance(error, reached):
    """The original turned on the spot while |yaw error| > 0.05 rad (stack.md section 6)."""
    sm = StateMachine(ORIGINAL_STATE_MACHINE, max_chain=1)
    sm.force(State.SET_YAW, 0, 0, 0.0, next_state=State.FOLLOW_PATH, target_yaw=NORTH)
    out = sm.step(FsmInputs(0, 0, NORTH - error, path=PATH_NORTH))
    assert (out.state is State.FOLLOW_PATH) == reached
    assert (out.mode in (Mode.CLOCKWISE_TURN, Mode.COUNTERCLOCKWISE_TURN)) == (not reached)
