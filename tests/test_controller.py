"""Controller laws (the original's report section 5) and waypoint selection (stack.md 6). The original's
law is ``ORIGINAL_CONTROLLER``; ``Controller(ORIGINAL_CONTROLLER)`` is the expert's (the tuned law)."""

import math

import numpy as np
import pytest

from awesomedog_gym.control import Command
from awesomedog_gym.experts.controller import ORIGINAL_CONTROLLER, ORIGINAL_FIXED_COMMANDS, Controller, ControllerConfig
from awesomedog_gym.experts.state_machine import Mode, State
from awesomedog_gym.experts.trajectory import Waypoint, select_waypoint


@pytest.mark.parametrize("d,speed", [(0.005, 0.0), (0.02, 0.2), (0.1, 0.8), (0.125, 1.0), (2.0, 1.0)])
def test_speed_gain_clamps(d, speed):
    ctl = Controller(ORIGINAL_CONTROLLER)
    assert ctl.speed_for(d) == pytest.approx(speed)
    cmd = ctl.command(Mode.DEFAULT, (0.0, 0.0), (d, 0.0), yaw=0.0)  # target straight ahead
    assert cmd.speed == pytest.approx(speed)
    assert cmd.turn == 0.0


@pytest.mark.parametrize(
    "d,s", [(0.0, 5.0), (0.1, 0.04 + 0.05 / 0.02), (0.5, 1.0 + 0.05 / 0.26), (1.0, 3.0 + 0.05 / 1.01), (2.0, 3.0 + 0.05 / 4.01)]
)
def test_distance_scaler_values(d, s):
    assert Controller.distance_scaler(d) == pytest.approx(s)


@pytest.mark.parametrize("side,sign", [(+1, -1), (-1, +1)])
def test_rotation_sign(side, sign):
    """Target to the left (cross > 0) -> turn counter-clockwise = negative; right -> positive."""
    ctl = Controller(ORIGINAL_CONTROLLER)
    ang = math.radians(30.0) * side  # cos 0.866: the normal (not slowed) branch
    d = 0.5
    cmd = ctl.command(Mode.DEFAULT, (1.0, 2.0), (1.0 + d * math.cos(ang), 2.0 + d * math.sin(ang)), yaw=0.0)
    mag = (4.0 + Controller.distance_scaler(d)) * (1.3 - math.cos(ang))
    assert cmd.turn == pytest.approx(sign * mag)
    assert cmd.speed == pytest.approx(1.0)


def test_rotation_sign_in_rotated_frame():
    ctl = Controller(ORIGINAL_CONTROLLER)
    # facing north: a target to the west is on the left -> counter-clockwise (negative)
    assert ctl.command(Mode.DEFAULT, (0, 0), (-0.3, 1.0), yaw=math.pi / 2).turn < 0
    assert ctl.command(Mode.DEFAULT, (0, 0), (0.3, 1.0), yaw=math.pi / 2).turn > 0


def test_off_heading_slows_and_turns_hard():
    ctl = Controller(ORIGINAL_CONTROLLER)
    cmd = ctl.command(Mode.DEFAULT, (0, 0), (0.0, 0.5), yaw=0.0)  # 90 deg left
    assert cmd.speed == pytest.approx(0.1)
    assert cmd.turn == pytest.approx(-max((4.0 + Controller.distance_scaler(0.5)) * 1.3, 6.0))
    behind = ctl.command(Mode.DEFAULT, (0, 0), (-0.5, 0.0), yaw=0.0)
    assert behind.speed == pytest.approx(0.1) and behind.turn == pytest.approx(-6.0)
    formula_only = Controller(ORIGINAL_CONTROLLER, hard_turn=None).command(Mode.DEFAULT, (0, 0), (-0.5, 0.0), yaw=0.0)
    assert formula_only.turn == pytest.approx(-(4.0 + Controller.distance_scaler(0.5)) * 0.3)


@pytest.mark.parametrize(
    "mode,cmd",
    [
        (Mode.CLOCKWISE_TURN, (0.0, 6.0, 1.0)),
        (Mode.COUNTERCLOCKWISE_TURN, (0.0, -6.0, 1.0)),
        (Mode.UPSTAIR, (-1.0, 0.0, 1.4)),
        (Mode.SLOPE, (1.0, 0.0, 1.2)),
        (Mode.STOP, (0.0, 0.0, 1.0)),
        (Mode.UPSTAIR_FORWARD, (1.0, 0.0, 1.4)),
    ],
)
def test_fixed_modes(mode, cmd):
    out = Controller(ORIGINAL_CONTROLLER).command(mode, (0, 0), (5, 5), yaw=1.0)
    assert out.as_array().tolist() == list(cmd)
    assert ORIGINAL_FIXED_COMMANDS[mode] == Command(*cmd)


def test_heading_source_velocity_vs_yaw():
    target = (0.0, 0.5)
    vel = Controller(ORIGINAL_CONTROLLER, heading_source="velocity")
    yaw = Controller(ORIGINAL_CONTROLLER, heading_source="yaw")
    # moving north while the body points east: the velocity says "on course", the yaw says "turn left"
    assert vel.command(Mode.DEFAULT, (0, 0), target, yaw=0.0, velocity_xy=(0.0, 0.3)).turn == 0.0
    assert yaw.command(Mode.DEFAULT, (0, 0), target, yaw=0.0, velocity_xy=(0.0, 0.3)).turn < 0.0
    # standing still: velocity heading falls back to the yaw
    assert vel.command(Mode.DEFAULT, (0, 0), target, yaw=0.0, velocity_xy=(0.0, 0.001)).turn < 0.0


def test_set_yaw_command_by_error_sign():
    ctl = Controller(ORIGINAL_CONTROLLER)
    assert ctl.set_yaw_command(0.0, 1.0).turn == -6.0  # target counter-clockwise
    assert ctl.set_yaw_command(0.0, -1.0).turn == 6.0
    assert ctl.set_yaw_command(3.0, -3.0).turn == -6.0  # short way across +-pi


def test_tuned_set_yaw_turns_a_small_error_out_slowly():
    """The tuned law turns on the spot in proportion to the yaw error (turn_gain per rad) up to
    max_turn; the original turns at 6 whatever the error."""
    tuned = Controller(ControllerConfig())
    small = tuned.set_yaw_command(0.0, 0.1)  # 0.1 rad counter-clockwise
    assert small.turn == pytest.approx(-tuned.turn_gain * 0.1) and -6.0 < small.turn < 0.0
    assert (small.speed, small.amplitude) == (0.0, 1.0)
    assert tuned.set_yaw_command(0.0, -0.1).turn == pytest.approx(tuned.turn_gain * 0.1)
    assert tuned.set_yaw_command(0.0, 1.0).turn == -6.0  # saturated beyond 0.5 rad
    assert tuned.set_yaw_command(3.0, -3.0).turn < 0.0  # the short way across +-pi
    assert Controller(ORIGINAL_CONTROLLER).set_yaw_command(0.0, 0.1).turn == -6.0


def test_gains_are_parameters():
    ctl = Controller(ORIGINAL_CONTROLLER, speed_gain=2.0, max_speed=0.5, turn_base=1.0)
    assert ctl.speed_for(0.2) == pytest.approx(0.4)
    assert ctl.speed_for(1.0) == pytest.approx(0.5)


# ----------------------------------------------------------------- waypoints
STRAIGHT = np.column_stack([0.05 * np.arange(60), np.zeros(60)])


def test_waypoint_is_first_point_beyond_min_ahead():
    wp = select_waypoint(STRAIGHT, (0.0, 0.0), (1.0, 0.0))
    assert wp.x == pytest.approx(0.4) and wp.y == 0.0
    assert wp.state is State.FOLLOW_PATH and wp.z == int(State.FOLLOW_PATH)


def test_waypoint_not_behind_direction_of_travel():
    # robot facing -x: every point 0.4..1 m ahead on the path is behind it -> a point just ahead on the path
    wp = select_waypoint(STRAIGHT, (0.0, 0.0), (-1.0, 0.0))
    assert 0.2 < wp.x <= 0.25 + 1e-9


def test_waypoint_does_not_cut_a_hairpin():
    leg1 = np.column_stack([0.05 * np.arange(41), np.zeros(41)])  # 2 m east
    leg2 = np.column_stack([np.full(17, 2.0), 0.05 * np.arange(1, 18)])  # 0.85 m north
    leg3 = np.column_stack([2.0 - 0.05 * np.arange(1, 41), np.full(40, 0.85)])  # back west
    path = np.vstack([leg1, leg2, leg3])
    wp = select_waypoint(path, (0.3, 0.0), (1.0, 0.0))
    assert wp.y == 0.0 and wp.x == pytest.approx(0.7)


def test_waypoint_near_goal_is_last_point_and_reached():
    wp = select_waypoint(STRAIGHT, (2.9, 0.0), (1.0, 0.0), state=State.SLOPE)
    assert wp.x == pytest.approx(STRAIGHT[-1, 0])
    assert wp.z == int(State.SLOPE)
    assert Waypoint(1.0, 1.0).reached((1.1, 1.15))
    assert not Waypoint(1.0, 1.0).reached((1.2, 1.1))


def test_tuned_law_slows_in_turns_and_turns_towards_the_target():
    ctl = Controller(law="tuned", max_speed=0.8, slow_cos=0.8, turn_gain=8.0)
    ahead = ctl.command(Mode.DEFAULT, (0.0, 0.0), (1.0, 0.0), yaw=0.0)
    assert ahead.speed == pytest.approx(0.8) and ahead.turn == pytest.approx(0.0)
    left = ctl.command(Mode.DEFAULT, (0.0, 0.0), (math.cos(0.3), math.sin(0.3)), yaw=0.0)
    right = ctl.command(Mode.DEFAULT, (0.0, 0.0), (math.cos(-0.3), math.sin(-0.3)), yaw=0.0)
    assert left.turn == pytest.approx(-2.4) and right.turn == pytest.approx(2.4)  # CCW is negative
    assert 0.2 <= left.speed < 0.8  # cos 0.3 = 0.955: slowed, not stopped
    behind = ctl.command(Mode.DEFAULT, (0.0, 0.0), (-1.0, 0.1), yaw=0.0)
    assert behind.speed == 0.0 and behind.turn == pytest.approx(-6.0)  # turn on the spot, left
    with pytest.raises(ValueError, match="law"):
        Controller(law="fast")


def test_old_names_of_the_original_law_and_commands_still_work_with_a_warning():
    from awesomedog_gym.experts import controller

    with pytest.warns(DeprecationWarning, match="law='seed' is deprecated.*law='original'"):
        old = Controller(law="seed")
    assert old.law == "original"
    new = Controller(law="original")
    for target in ((0.3, 0.4), (-1.0, 2.0), (0.0, -0.5)):
        assert old.track((0.0, 0.0), target, (1.0, 0.0)) == new.track((0.0, 0.0), target, (1.0, 0.0))
    with pytest.warns(DeprecationWarning, match="FIXED_COMMANDS is deprecated.*ORIGINAL_FIXED_COMMANDS"):
        assert controller.FIXED_COMMANDS is controller.ORIGINAL_FIXED_COMMANDS
    with pytest.raises(ValueError, match="law must be 'original' or 'tuned'"):
        Controller(law="ours")
