"""Scripted gait: the hard requirements, each as a deterministic simulation.

Every run spawns the trunk at the standing height with the joints at DEFAULT_POSE, holds
that for 0.5 s (``gait_sim.simulate``), then commands the gait at 50 Hz with 10 physics
steps of 0.002 s per control step, as the env does.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from awesomedog_gym.gait import (
    AMPLITUDE_RANGE,
    TROT_HEIGHT,
    Gait,
    ScriptedGait,
    ScriptedGaitConfig,
    SinusoidalGait,
    clip_command,
)
from awesomedog_gym.gait_sim import flat_track, line_follower, simulate
from awesomedog_gym.robot import DEFAULT_POSE, FOOT_RADIUS, NOMINAL_HEIGHT, RobotReader, RobotState, leg_ik
from awesomedog_gym.track import Track
from awesomedog_gym.world import build_world

NORTH = math.pi / 2


@pytest.fixture(scope="module")
def flat():
    model, _ = build_world(flat_track())
    return model


@pytest.fixture(scope="module")
def course():
    track = Track.load("course")
    model, _ = build_world(track)
    return model, track


def _state(**kw) -> RobotState:
    base = dict(
        time=0.0,
        joint_pos=DEFAULT_POSE.copy(),
        joint_vel=np.zeros(8),
        lin_vel=np.zeros(3),
        ang_vel=np.zeros(3),
        gravity=np.array([0.0, 0.0, -1.0]),
        foot_contact=np.ones(4, dtype=bool),
        height=0.25,
    )
    base.update(kw)
    return RobotState(**base)


# ----------------------------------------------------------------------------- interface
def test_interface_and_command_clipping():
    gait = ScriptedGait()
    assert isinstance(gait, Gait) and isinstance(SinusoidalGait(), Gait)
    np.testing.assert_allclose(clip_command([np.nan, np.inf, -np.inf]), [0.0, 0.0, 1.0])
    np.testing.assert_allclose(clip_command([5.0, -20.0, 9.0]), [1.0, -6.0, AMPLITUDE_RANGE[1]])
    np.testing.assert_allclose(clip_command([0.3]), [0.3, 0.0, 1.0])
    for cmd in ([np.nan, 3.0, 1.0], [1e9, -1e9, -1e9], [1.0, 6.0, 1.6], [-1.0, -6.0, 0.5]):
        for _ in range(30):
            q = gait.targets(np.array(cmd), _state())
            assert q.shape == (8,) and np.all(np.isfinite(q))
            assert np.all(np.abs(q[0::2]) <= 1.6) and np.all((q[1::2] >= -2.7) & (q[1::2] <= -0.1))
    # a zero command right after reset holds the feet under the hips at the trot's height (not the spawn's pose)
    gait.reset()
    hip, knee = leg_ik(0.0, -(TROT_HEIGHT - FOOT_RADIUS))
    np.testing.assert_allclose(gait.targets(np.zeros(3), _state()), [float(hip), float(knee)] * 4, atol=1e-6)
    assert TROT_HEIGHT < NOMINAL_HEIGHT
    with pytest.raises(TypeError):
        ScriptedGait(no_such_parameter=1.0)
    assert ScriptedGait(ScriptedGaitConfig(period=0.5), duty=0.55).cfg.period == 0.5


def test_desired_speed_applies_the_climb_scaling():
    gait = ScriptedGait()
    assert gait.desired_speed([0.5, 2.0, 1.0]) == pytest.approx(0.5)
    assert gait.desired_speed([1.0, 0.0, 1.4]) == pytest.approx(gait.cfg.climb_speed_scale)
    assert gait.desired_speed([1.0, 0.0, 1.2]) == pytest.approx(1.0 - 0.5 * (1.0 - gait.cfg.climb_speed_scale))
    assert gait.desired_speed([np.nan, 0.0, 1.0]) == 0.0 and gait.desired_speed([-3.0, 0.0, 1.0]) == -1.0


def test_climbing_lets_the_loop_integrals_go():
    """The speed and yaw-rate integrals learn a flat-ground bias; at amplitude 1.4 (climbing) they
    stop learning and leak away, as at a standstill: a blocked climb's errors are the obstacle's."""
    blocked = _state()  # standing still whatever is asked: both errors stay the full command
    walk, climb = ScriptedGait(), ScriptedGait()
    for gait, amplitude in ((walk, 1.0), (climb, 1.4)):
        for _ in range(50):  # 1 s of walking: the integrals learn the bias
            gait.targets(np.array([1.0, 2.0, 1.0]), blocked)
        learnt = (gait.speed_i, gait.yaw_i)
        for _ in range(100):
            gait.targets(np.array([1.0, 2.0, amplitude]), blocked)
    assert learnt[0] > 0.2 and learnt[1] < -0.5
    assert walk.speed_i == walk.cfg.speed_i_clamp and walk.yaw_i == -walk.cfg.yaw_i_clamp  # still learning
    assert abs(climb.speed_i) < 0.05 * learnt[0] and abs(climb.yaw_i) < 0.05 * abs(learnt[1])  # let go


def test_deterministic(flat):
    a = simulate(flat, ScriptedGait(), (0.7, 1.0, 1.0), 2.0)
    b = simulate(flat, ScriptedGait(), (0.7, 1.0, 1.0), 2.0)
    np.testing.assert_array_equal(a.xyz, b.xyz)


# ----------------------------------------------------------------------------- flat ground
def test_forward_speed_one(flat):
    r = simulate(flat, ScriptedGait(), (1.0, 0.0, 1.0), 10.0)
    fwd, side = r.displacement_body()
    assert not r.fell
    assert fwd >= 3.0  # the requirement; we reach about 9.5 m (1.07 m/s after the start-up)
    assert fwd >= 7.0, f"forward speed regressed: {fwd:.2f} m in 10 s"
    assert abs(side) < 0.5


@pytest.mark.parametrize("speed", [0.5, -0.5])
def test_speed_tracking(flat, speed):
    r = simulate(flat, ScriptedGait(), (speed, 0.0, 1.0), 8.0)
    assert not r.fell
    assert r.mean_speed(skip=2.0) == pytest.approx(speed, abs=0.1)


def test_backward(flat):
    r = simulate(flat, ScriptedGait(), (-1.0, 0.0, 1.0), 10.0)
    fwd, side = r.displacement_body()
    assert not r.fell
    assert fwd <= -1.5  # we reach about -9.5 m
    assert abs(side) < 0.5


@pytest.mark.parametrize("turn", [6.0, -6.0])
def test_turn_on_the_spot(flat, turn):
    r = simulate(flat, ScriptedGait(), (0.0, turn, 1.0), 5.0)
    assert not r.fell
    rotated = r.yaw[-1] - r.yaw[0]
    # turn positive = clockwise = yaw decreasing
    assert -math.copysign(1.0, turn) * rotated >= math.radians(90), f"rotated {math.degrees(rotated):.0f} deg"
    assert np.max(np.linalg.norm(r.xyz[:, :2] - r.xyz[0, :2], axis=1)) < 0.4


@pytest.mark.parametrize("turn", [3.0, -3.0])
def test_turn_while_walking(flat, turn):
    r = simulate(flat, ScriptedGait(), (0.6, turn, 1.0), 6.0)
    assert not r.fell
    rotated = r.yaw[-1] - r.yaw[0]
    assert -math.copysign(1.0, turn) * rotated >= math.radians(60)
    assert r.forward_speed(skip=1.0) > 0.3  # it curves while walking, not on the spot


def test_zero_command_stands_still(flat):
    r = simulate(flat, ScriptedGait(), (0.0, 0.0, 1.0), 3.0)
    assert not r.fell
    assert np.max(np.linalg.norm(r.xyz[:, :2] - r.xyz[0, :2], axis=1)) < 0.1
    assert abs(r.yaw[-1] - r.yaw[0]) < 0.05


def test_stops_after_walking(flat):
    commands = lambda t, s, p: np.array([1.0 if t < 3.0 else 0.0, 0.0, 1.0])  # noqa: E731
    r = simulate(flat, ScriptedGait(), commands, 6.0)
    assert not r.fell
    i = int(np.searchsorted(r.time, 5.0))
    assert np.linalg.norm(r.xyz[-1, :2] - r.xyz[i, :2]) < 0.05  # at rest within 2 s of the stop


def test_command_sequence_does_not_fall(flat):
    seq = [
        (1.0, 0.0, 1.0),
        (0.8, 6.0, 1.0),
        (-0.7, -4.0, 1.2),
        (0.0, -6.0, 1.0),
        (0.5, 2.0, 1.4),
        (-1.0, 6.0, 1.0),
        (1.0, -6.0, 1.4),
    ]
    commands = lambda t, s, p: np.array(seq[min(int(t / 2.0), len(seq) - 1)])  # noqa: E731
    r = simulate(flat, ScriptedGait(), commands, 2.0 * len(seq))
    assert not r.fell, f"fell at {r.fall_time:.1f} s"


# ----------------------------------------------------------------------------- climbing (course, corridor D)
# (name, line x, start y, done when the trunk is past y): trunk x = 5.5 (5.6 for the slope hump), heading north
OBSTACLES = [("step", 5.5, 1.2, 3.3), ("slope", 5.6, 3.1, 5.0), ("stair", 5.5, 5.0, 7.1)]


def _climb(course, x, y0, y_done, speed, amplitude=1.4):
    model, track = course
    commands = line_follower((x, y0), NORTH, speed=speed, amplitude=amplitude)
    heading = NORTH if speed > 0 else -NORTH  # backwards: facing south, walking north
    r = simulate(model, ScriptedGait(), commands, 20.0, (x, y0, heading), track=track, until=lambda p: p[1] > y_done)
    assert not r.fell, f"fell at {r.fall_time:.1f} s, y = {r.xyz[-1, 1]:.2f}"
    assert r.xyz[-1, 1] > y_done, f"stuck at y = {r.xyz[-1, 1]:.2f}"
    assert r.time[-1] < 12.0  # 4-7 s each
    assert np.max(np.abs(r.xyz[:, 0] - x)) < 0.3  # cones stand at x = 4.65 and 6.42
    return r


@pytest.mark.parametrize("speed", [1.0, 0.6])
@pytest.mark.parametrize("name,x,y0,y_done", OBSTACLES, ids=[o[0] for o in OBSTACLES])
def test_climb_forward(course, name, x, y0, y_done, speed):
    _climb(course, x, y0, y_done, speed)


@pytest.mark.parametrize("name,x,y0,y_done", OBSTACLES, ids=[o[0] for o in OBSTACLES])
def test_climb_backward(course, name, x, y0, y_done):
    """The seed climbed backwards (amplitude 1.4, speed -1); it works here too (not a hard requirement)."""
    _climb(course, x, y0, y_done, -0.8)


def test_slope_at_nominal_amplitude(course):
    """The slope hump (+-10 deg) needs no raised amplitude."""
    model, track = course
    commands = line_follower((5.6, 3.1), NORTH, speed=0.8, amplitude=1.0)
    r = simulate(model, ScriptedGait(), commands, 20.0, (5.6, 3.1, NORTH), track=track, until=lambda p: p[1] > 5.0)
    assert not r.fell and r.xyz[-1, 1] > 5.0


# ----------------------------------------------------------------------------- the course's law
def test_sinusoidal_baseline_runs(flat):
    gait = SinusoidalGait()
    q = gait.targets(np.array([0.0, 0.0, 1.0]), _state())
    np.testing.assert_allclose(q[0::2], math.radians(15.0))  # thigh offset 15 deg
    np.testing.assert_allclose(q[1::2], math.radians(-35.0))  # shank offset -35 deg
    r = simulate(flat, SinusoidalGait(), (1.0, 0.0, 1.0), 4.0)
    assert not r.fell
    assert np.all(np.isfinite(r.xyz))
    assert abs(r.mean_speed(skip=1.0)) < 0.2  # the literal law barely moves our dog (reported, not a goal)


def test_reader_matches_gait_conventions(flat):
    """Gravity in the body frame is (0, 0, -1) when level, and a standing dog reports contact on all feet."""
    data = mujoco.MjData(flat)
    from awesomedog_gym.gait_sim import spawn

    spawn(flat, data, 0.0, 0.0, 0.3)
    mujoco.mj_step(flat, data, nstep=100)
    s = RobotReader(flat).read(data)
    np.testing.assert_allclose(s.gravity, [0.0, 0.0, -1.0], atol=0.02)
    assert s.foot_contact.all()
