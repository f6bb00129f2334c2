"""Walk-v0's parts: the one description of its observation, the pure randomisation functions and
the terrain generator."""

import itertools

import numpy as np
import pytest

from awesomedog_gym.envs.walk import WalkEnv
from awesomedog_gym.envs.walk_observation import (
    FIELDS,
    OBS_FIELDS,
    OPTIONAL_FIELDS,
    TURN_SCALE,
    build_observation,
    field_slice,
    observation_dim,
    observation_layout,
    observed_options,
)
from awesomedog_gym.envs.walk_randomization import (
    DR_DEFAULTS,
    DynamicsFactors,
    NominalDynamics,
    apply_dynamics,
    draw_factors,
    noisy_state,
    parse_domain_randomization,
    randomized_dynamics,
)
from awesomedog_gym.envs.walk_terrain import make_terrain
from awesomedog_gym.robot import DEFAULT_POSE, RobotState

FLAGS = list(itertools.product((False, True), repeat=4))  # residual, foot contact, height scan, yaw rate cycle


def _state() -> RobotState:
    """A state whose every reading is distinct, so a field written to the wrong place shows."""
    return RobotState(
        time=0.0,
        joint_pos=DEFAULT_POSE + np.arange(8) * 0.01,
        joint_vel=np.arange(8) + 10.0,
        lin_vel=np.array([0.3, -0.2, 0.1]),
        ang_vel=np.array([0.4, 0.8, -1.2]),
        gravity=np.array([0.1, 0.2, -0.97]),
        foot_contact=np.array([True, False, True, False]),
        height=0.25,
        height_scan=np.linspace(-2.0, 2.0, 18),
    )


@pytest.mark.parametrize("flags", FLAGS)
def test_layout_dim_and_slices_derive_from_one_description(flags):
    layout = observation_layout(*flags)
    assert observation_dim(*flags) == sum(n for _, n, _ in layout)
    assert [name for name, _, _ in layout][: len(OBS_FIELDS)] == [f[0] for f in OBS_FIELDS]
    assert observed_options([list(f) for f in layout]) == dict(zip(OPTIONAL_FIELDS, flags[1:]))
    starts = [field_slice(name, *flags).start for name, _, _ in layout]
    assert starts == list(np.cumsum([0] + [n for _, n, _ in layout[:-1]]))


@pytest.mark.parametrize("flags", FLAGS)
def test_every_field_lands_in_its_slice_with_its_scale(flags):
    residual, contact, scan, cycle = flags
    state, command, phase, prev = _state(), np.array([0.5, 3.0, 1.2]), 0.25, np.full(8, 0.7, dtype=np.float32)
    targets = DEFAULT_POSE + 0.05 if residual else None
    obs = build_observation(state, command, phase, prev, targets, None, contact, scan, 0.9 if cycle else None)
    assert obs.shape == (observation_dim(*flags),) and obs.dtype == np.float32
    expected = {
        "joint_pos": np.arange(8) * 0.01,
        "joint_vel": 0.1 * (np.arange(8) + 10.0),
        "lin_vel": state.lin_vel,
        "ang_vel": 0.25 * state.ang_vel,
        "gravity": state.gravity,
        "command": [0.5, 3.0 / TURN_SCALE, 0.2],
        "phase": [1.0, 0.0],
        "prev_action": prev,
        "gait_targets": np.full(8, 0.05),
        "foot_contact": [1.0, 0.0, 1.0, 0.0],
        "height_scan": 5.0 * np.clip(state.height_scan, -1.0, 1.0),
        "yaw_rate_cycle": [0.25 * 0.9],
    }
    for name, _, _ in observation_layout(*flags):
        np.testing.assert_allclose(obs[field_slice(name, *flags)], expected[name], rtol=1e-6, atol=1e-7, err_msg=name)


def test_field_names_are_unique_and_the_optional_ones_follow_the_keywords():
    assert len({f.name for f in FIELDS}) == len(FIELDS)
    assert list(OPTIONAL_FIELDS) == ["observe_foot_contact", "observe_height_scan", "observe_yaw_rate_cycle"]
    env = WalkEnv(residual=True, observe_foot_contact=True, observe_yaw_rate_cycle=True)
    assert env.observation_space.shape == (observation_dim(True, True, False, True),)


def test_a_missing_height_scan_is_named():
    state = _state()
    state.height_scan = None
    with pytest.raises(ValueError, match="needs a height scan of 18 readings, but the state carries none"):
        build_observation(state, np.zeros(3), 0.0, np.zeros(8), height_scan=True)


# ----------------------------------------------------------------------------- randomisation
def test_factors_span_the_ranges_and_are_nominal_when_off():
    dr = parse_domain_randomization({"friction": (0.5, 1.5), "kp": (0.9, 1.1)})
    lo, hi = draw_factors(np.zeros(3), dr), draw_factors(np.full(3, 1.0), dr)
    assert (lo.friction, lo.mass, lo.kp) == (0.5, DR_DEFAULTS["mass"][0], 0.9)
    assert (hi.friction, hi.mass, hi.kp) == pytest.approx((1.5, DR_DEFAULTS["mass"][1], 1.1))
    assert draw_factors(np.array([0.3, 0.6, 0.9]), None) == DynamicsFactors()
    assert parse_domain_randomization(False) is None and parse_domain_randomization(True) == DR_DEFAULTS


def test_randomized_dynamics_scale_the_nominal_values_and_apply_restores_them():
    env = WalkEnv(terrain="steps", n_terrains=1)
    model, nominal = env.model, env._v.nominal
    p = randomized_dynamics(nominal, DynamicsFactors(0.5, 2.0, 1.5))
    np.testing.assert_array_equal(p["friction"], nominal.friction * 0.5)
    assert p["mass"] == nominal.mass * 2.0
    np.testing.assert_array_equal(p["inertia"], nominal.inertia * 2.0)
    np.testing.assert_array_equal(p["bias"], -p["gain"])
    np.testing.assert_array_equal(nominal.kp, NominalDynamics.from_model(model, env._v.ids).kp)  # pure: nothing written
    apply_dynamics(model, nominal, DynamicsFactors(0.5, 2.0, 1.5))
    assert model.body_mass[nominal.trunk_body] == nominal.mass * 2.0
    apply_dynamics(model, nominal, DynamicsFactors())
    np.testing.assert_array_equal(model.geom_friction[nominal.terrain_geoms, 0], nominal.friction)
    np.testing.assert_array_equal(model.actuator_gainprm[:, 0], nominal.kp)


def test_sensor_noise_copies_the_state_and_follows_its_generator():
    state = _state()
    a = noisy_state(state, np.random.default_rng(3), 1.0)
    b = noisy_state(state, np.random.default_rng(3), 1.0)
    assert a is not state and np.array_equal(a.joint_pos, b.joint_pos) and not np.array_equal(a.joint_pos, state.joint_pos)
    assert np.linalg.norm(a.gravity) == pytest.approx(1.0)
    np.testing.assert_array_equal(state.joint_pos, _state().joint_pos)  # the true state is untouched
    assert noisy_state(state, np.random.default_rng(3), 0.0) is state


# ----------------------------------------------------------------------------- terrain
@pytest.mark.parametrize("kind", ["flat", "steps", "slopes"])
def test_terrain_is_a_function_of_its_generator(kind):
    (t1, ys1, zs1), (t2, ys2, zs2) = (make_terrain(kind, np.random.default_rng(7)) for _ in range(2))
    np.testing.assert_array_equal(ys1, ys2)
    np.testing.assert_array_equal(zs1, zs2)
    assert t1.boxes == t2.boxes and t1.ramps == t2.ramps
    if kind != "flat":
        _, _, zs3 = make_terrain(kind, np.random.default_rng(8))
        assert len(zs3) != len(zs1) or not np.array_equal(zs3, zs1)
