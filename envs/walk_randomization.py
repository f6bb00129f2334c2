"""Walk-v0's domain randomisation, as pure functions (in the manner of MuJoCo Playground's ``randomize.py``).

Each reset draws three uniforms ``u`` in [0, 1) (always, so the episode's other draws do not
depend on whether randomisation is on); :func:`draw_factors` maps them into the configured
ranges, :func:`randomized_dynamics` turns the model's nominal values and those factors into
the parameters to use, and :func:`apply_dynamics` writes them into the model. Sensor noise is
:func:`noisy_state`: a noisy copy of what the robot reads, the true state untouched.

Ranges (``domain_randomization=True`` uses :data:`DR_DEFAULTS`; a dict overrides some):
``friction`` x the sliding friction of the floor and terrain, ``mass`` x the trunk mass (and
its inertia), ``kp`` x every actuator's position gain, and ``sensor_noise`` x the Gaussian
noise of :data:`NOISE_STD`.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import mujoco
import numpy as np

from awesomedog_gym.robot import N_JOINTS, RobotState
from awesomedog_gym.world import WorldIds

#: The ranges ``domain_randomization=True`` draws from (factors of the nominal values) and the noise scale.
DR_DEFAULTS: dict[str, Any] = {
    "friction": (0.6, 1.25),
    "mass": (0.85, 1.15),
    "kp": (0.85, 1.15),
    "sensor_noise": 1.0,
}
#: The scaled quantities, in the order of the three uniforms drawn per reset.
DYNAMICS_KEYS = ("friction", "mass", "kp")
#: Sensor noise at ``sensor_noise`` 1: standard deviations of joint positions (rad), joint
#: velocities (rad/s), body velocity (m/s), body rates (rad/s), gravity direction (unit) and
#: height-scan readings (m).
NOISE_STD = {"joint_pos": 0.01, "joint_vel": 0.2, "lin_vel": 0.05, "ang_vel": 0.05, "gravity": 0.02, "height_scan": 0.01}


def parse_domain_randomization(dr: bool | dict[str, Any] | None) -> dict[str, Any] | None:
    """The ranges of a ``domain_randomization`` keyword: None (off) for False/None,
    :data:`DR_DEFAULTS` for True, the defaults with a dict's entries on top; bad ones raise ``ValueError``."""
    if dr is False or dr is None:
        return None
    if dr is True:
        return dict(DR_DEFAULTS)
    if not isinstance(dr, dict):
        raise ValueError(f"domain_randomization must be True, False or a dict, got {dr!r}")
    bad = set(dr) - set(DR_DEFAULTS)
    if bad:
        raise ValueError(f"unknown domain_randomization keys {sorted(bad)}; known: {sorted(DR_DEFAULTS)}")
    out = {**DR_DEFAULTS, **dr}
    for k in DYNAMICS_KEYS:
        lo, hi = out[k]
        if not (0 < lo <= hi):
            raise ValueError(f"domain_randomization[{k!r}] must be (low, high) with 0 < low <= high, got {out[k]}")
    if not out["sensor_noise"] >= 0:
        raise ValueError(f"domain_randomization['sensor_noise'] must be >= 0, got {out['sensor_noise']}")
    return out


@dataclass(frozen=True)
class NominalDynamics:
    """The compiled model's values that randomisation scales: the terrain geoms (every geom not
    the robot's) and their sliding friction, the trunk body, its mass (kg) and inertia, and the
    actuators' position gains."""

    terrain_geoms: np.ndarray
    friction: np.ndarray
    trunk_body: int
    mass: float
    inertia: np.ndarray
    kp: np.ndarray

    @classmethod
    def from_model(cls, model: mujoco.MjModel, ids: WorldIds) -> "NominalDynamics":
        robot = set(ids.robot_geoms.tolist())
        terrain = np.array([g for g in range(model.ngeom) if g not in robot], dtype=np.int64)
        trunk = ids.trunk_body
        return cls(
            terrain,
            model.geom_friction[terrain, 0].copy(),
            trunk,
            float(model.body_mass[trunk]),
            model.body_inertia[trunk].copy(),
            model.actuator_gainprm[:, 0].copy(),
        )


@dataclass(frozen=True)
class DynamicsFactors:
    """Factors of the nominal friction, trunk mass and position gain (1: nominal)."""

    friction: float = 1.0
    mass: float = 1.0
    kp: float = 1.0


def draw_factors(u: np.ndarray, dr: dict[str, Any] | None) -> DynamicsFactors:
    """The factors for three uniforms ``u`` in [0, 1) (:data:`DYNAMICS_KEYS` order): ``low + u * (high - low)``
    of each range; nominal when randomisation is off (``dr`` None)."""
    if dr is None:
        return DynamicsFactors()
    lo = np.array([dr[k][0] for k in DYNAMICS_KEYS])
    hi = np.array([dr[k][1] for k in DYNAMICS_KEYS])
    return DynamicsFactors(*(lo + u * (hi - lo)))


def randomized_dynamics(nominal: NominalDynamics, factors: DynamicsFactors) -> dict[str, np.ndarray]:
    """The model parameters for ``factors``: terrain friction, trunk mass and inertia, and the
    position actuators' gain and bias (``bias = -kp``, which makes them position servos)."""
    kp = nominal.kp * factors.kp
    return {
        "friction": nominal.friction * factors.friction,
        "mass": nominal.mass * factors.mass,
        "inertia": nominal.inertia * factors.mass,
        "gain": kp,
        "bias": -nominal.kp * factors.kp,
    }


def apply_dynamics(model: mujoco.MjModel, nominal: NominalDynamics, factors: DynamicsFactors) -> None:
    """Write :func:`randomized_dynamics` into ``model``."""
    p = randomized_dynamics(nominal, factors)
    model.geom_friction[nominal.terrain_geoms, 0] = p["friction"]
    model.body_mass[nominal.trunk_body] = p["mass"]
    model.body_inertia[nominal.trunk_body] = p["inertia"]
    model.actuator_gainprm[:, 0] = p["gain"]
    model.actuator_biasprm[:, 1] = p["bias"]


def noisy_state(state: RobotState, rng: np.random.Generator, scale: float) -> RobotState:
    """A copy of ``state`` with Gaussian sensor noise of ``scale`` x :data:`NOISE_STD` (drawn from
    ``rng`` in this order: joint positions, joint velocities, body velocity, body rates, gravity,
    height scan); the gravity direction is renormalised. ``scale`` 0: ``state`` itself."""
    if scale <= 0:
        return state
    state = replace(state)  # noise goes on a copy: the true state is not changed
    r, s = rng, scale
    state.joint_pos = state.joint_pos + r.normal(0.0, s * NOISE_STD["joint_pos"], N_JOINTS)
    state.joint_vel = state.joint_vel + r.normal(0.0, s * NOISE_STD["joint_vel"], N_JOINTS)
    state.lin_vel = state.lin_vel + r.normal(0.0, s * NOISE_STD["lin_vel"], 3)
    state.ang_vel = state.ang_vel + r.normal(0.0, s * NOISE_STD["ang_vel"], 3)
    g = state.gravity + r.normal(0.0, s * NOISE_STD["gravity"], 3)
    state.gravity = g / np.linalg.norm(g)
    if state.height_scan is not None:
        state.height_scan = state.height_scan + r.normal(0.0, s * NOISE_STD["height_scan"], len(state.height_scan))
    return state
