"""State machine: every transition of the tables from a constructed situation, plus whole runs."""

import math

import numpy as np
import pytest

from awesomedog_gym.experts.detection import ObstacleKind
from awesomedog_gym.experts.state_machine import (
    TRANSITIONS,
    TRANSITIONS_FORWARD_CLIMB,
    Condition,
    FsmInputs,
    Mode,
    State,
    StateMachine,
    YawGoal,
    wrap_angle,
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
        dict(next_state=State.UPSTAIR, target_yaw=NORTH + 0.03), {}, moved(0.0),
    ),
    (State.INITIAL, Condition.INITIAL_DONE): ({}, {}, moved(0.35)),
    (State.FOLLOW_PATH, Condition.NEAR_GOAL): ({}, {}, moved(0.1, distance_to_goal=0.2)),
    (State.FOLLOW_PATH, Condition.OBSTACLE_STEP): ({}, {}, moved(1.0, obstacle_ahead=True)),
    (State.FOLLOW_PATH, Condition.OBSTACLE_SLOPE): (
        {}, dict(detection="classify"), moved(1.0, obstacle_kind=ObstacleKind.SLOPE),
    ),
    (State.UPSTAIR, Condition.PAST_OBSTACLE): ({}, {}, moved(-1.05, yaw=-NORTH)),
    (State.DOWN_STAIR, Condition.DOWN_DONE): ({}, {}, moved(0.0, yaw=-NORTH)),
    (State.SLOPE, Condition.PAST_OBSTACLE): ({}, {}, moved(1.25)),
}


def run_entry(table_name, key):
    state, cond = key
    force_kw, sm_kw, inputs = SCENARIOS[key]
    sm = StateMachine(climb_backwards=(table_name == "original"), max_chain=1, **sm_kw)
    sm.force(state, 0.0, 0.0, NORTH, **force_kw)
    sm.approach_yaw = NORTH
    out = sm.step(inputs)
    return sm, out


TABLE_CASES = [("original", k) for k in TRANSITIONS] + [("forward", k) for k in TRANSITIONS_FORWARD_CLIMB]


def test_every_table_entry_has_a_scenario():
    assert set(TRANSITIONS) | set(TRANSITIONS_FORWARD_CLIMB) <= set(SCENARIOS)


@pytest.mark.parametrize("table_name,key", TABLE_CASES, ids=[f"{t}:{k[0].name}+{k[1].name}" for t, k in TABLE_CASES])
def test_transition_from_table(table_name, key):
    table = TRANSITIONS if table_name == "original" else TRANSITIONS_FORWARD_CLIMB
    tr = table[key]
    sm, out = run_entry(table_name, key)
    expected = tr.to if tr.to is not None else SCENARIOS[key][0]["next_state"]
    assert out.state is expected
    assert out.transitions == [(key[0], key[1], expected)]
    if expected is State.SET_YAW:
        assert out.next_state is tr.then
        want = {YawGoal.FACE_AWAY: wrap_angle(NORTH + math.pi), YawGoal.APPROACH: NORTH}[tr.yaw]
        assert out.target_yaw == pytest.approx(want)
        assert out.mode in (Mode.CLOCKWISE_TURN, Mode.COUNTERCLOCKWISE_TURN)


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
    sm = StateMachine(max_chain=1)
    sm.force(state, 0.0, 0.0, NORTH)
    out = sm.step(inputs)
    assert out.state is state and out.transitions == []


def test_set_yaw_turn_direction_and_pending_state():
    sm = StateMachine()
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
    sm = StateMachine(initial_yaw=NORTH)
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
    sm = StateMachine(detection="original")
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
    sm = StateMachine(climb_backwards=False)
    sm.force(State.FOLLOW_PATH, 0, 0, NORTH)
    out = drive(sm, [(0, 1.0, NORTH)], obstacle_ahead=True)
    assert out.state is State.UPSTAIR and out.mode is Mode.UPSTAIR_FORWARD
    out = drive(sm, [(0, 2.05, NORTH)])
    assert out.state is State.FOLLOW_PATH


@pytest.mark.parametrize(
    "kind,state",
    [(ObstacleKind.STEP, State.SET_YAW), (ObstacleKind.STAIR, State.SET_YAW), (ObstacleKind.SLOPE, State.SLOPE), (ObstacleKind.NONE, State.FOLLOW_PATH)],
)
def test_classify_detection_maps_kinds(kind, state):
    sm = StateMachine(detection="classify", max_chain=1)
    sm.force(State.FOLLOW_PATH, 0, 0, NORTH)
    out = drive(sm, [(0, 1.0, NORTH)], obstacle_kind=kind, obstacle_ahead=True)
    assert out.state is state
    if state is State.SET_YAW:
        assert out.next_state is State.UPSTAIR


def test_follow_path_without_path_holds():
    sm = StateMachine()
    sm.force(State.FOLLOW_PATH, 0, 0, NORTH)
    out = sm.step(FsmInputs(0, 0.1, NORTH, path=None))
    assert out.state is State.FOLLOW_PATH and out.mode is Mode.STOP
    out = sm.step(FsmInputs(0, 0.1, NORTH, path=PATH_NORTH))
    assert out.mode is Mode.DEFAULT


def test_distance_in_state_counts_from_the_entry_point_or_takes_odometry():
    sm = StateMachine(climb_backwards=False)
    sm.force(State.SLOPE, 1.0, 2.0, NORTH)
    assert sm.distance_in_state(FsmInputs(4.0, 6.0, NORTH)) == pytest.approx(5.0)
    assert sm.distance_in_state(FsmInputs(4.0, 6.0, NORTH, travelled=0.7)) == pytest.approx(0.7)


def test_old_names_of_the_original_detection_still_work_with_a_warning():
    with pytest.warns(DeprecationWarning) as warned:
        sm = StateMachine(detection="seed", seed_sequence=(ObstacleKind.SLOPE,))
    messages = " ".join(str(w.message) for w in warned)
    assert "detection='seed' is deprecated" in messages and "seed_sequence=...) is deprecated" in messages
    assert sm.detection == "original" and sm.original_sequence == (ObstacleKind.SLOPE,)
    states = []
    for y, ahead in ((0.0, False), (0.4, False), (1.0, True), (1.0, True)):
        states.append(sm.step(FsmInputs(0.0, y, NORTH, path=PATH_NORTH + [0.0, y], obstacle_ahead=ahead)).state)
    assert states[1] is State.FOLLOW_PATH and states[-1] is State.SLOPE  # the first detection takes the given kind
    with pytest.raises(ValueError, match="detection must be 'original' or 'classify'"):
        StateMachine(detection="ours")
