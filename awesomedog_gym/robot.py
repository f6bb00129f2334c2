"""The robot: joint layout, default pose and the state every gait reads.

Joint order (actuators and ``RobotState.joint_pos``): FL_hip, FL_knee,
FR_hip, FR_knee, RL_hip, RL_knee, RR_hip, RR_knee. Angles in radians; all
hinge axes along body +y, so a positive angle swings the distal part
backwards; knees bend backwards (negative angles). Body frame: x forward,
y left, z up.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from awesomedog_gym.clipping import clip

if TYPE_CHECKING:  # height_scan imports this module
    from awesomedog_gym.height_scan import HeightScanner

LEGS = ("FL", "FR", "RL", "RR")
JOINT_NAMES = tuple(f"{leg}_{j}" for leg in LEGS for j in ("hip", "knee"))
N_JOINTS = len(JOINT_NAMES)
THIGH_LENGTH = 0.141
SHANK_LENGTH = 0.140
FOOT_RADIUS = 0.02
HIP_X = 0.175  # fore-aft offset of the hips from the trunk centre, m
HIP_Y = 0.165  # lateral offset of the leg planes, m
SPAWN_HEIGHT = 0.285  # trunk centre height at spawn, m (course.md)

# Standing pose (the spawn's and the joint actions' zero): feet under the hips at a trunk height of
# NOMINAL_HEIGHT. The scripted trot holds its trunk lower, at gait.TROT_HEIGHT, to climb.
NOMINAL_HEIGHT = 0.25


def leg_ik(x: np.ndarray | float, z: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
    """Hip and knee angles (rad) that put the foot centre at (x, z) relative to the hip, sagittal plane.

    x forward, z up (z < 0 below the hip), metres. Knee-backwards solution; targets
    beyond reach are pulled in to 99.9% of the leg length.
    """
    x = np.asarray(x, dtype=float)
    z = np.asarray(z, dtype=float)
    r = np.hypot(x, z)
    reach = 0.999 * (THIGH_LENGTH + SHANK_LENGTH)
    scale = np.minimum(1.0, reach / np.maximum(r, 1e-9))
    x, z, r = x * scale, z * scale, np.minimum(r, reach)
    cos_knee = (r**2 - THIGH_LENGTH**2 - SHANK_LENGTH**2) / (2 * THIGH_LENGTH * SHANK_LENGTH)
    # negative: the knee bends backwards
    knee = -np.arccos(clip(cos_knee, -1.0, 1.0))
    # Direction of the foot from the hip, as an angle from straight down, positive backwards (about +y).
    phi = np.arctan2(-x, -z)
    # Offset of the thigh from the hip-foot line: the shank swings forward when the knee is negative.
    alpha = np.arctan2(SHANK_LENGTH * np.sin(-knee), THIGH_LENGTH + SHANK_LENGTH * np.cos(knee))
    hip = phi + alpha
    return hip, knee


def _default_pose() -> np.ndarray:
    hip, knee = leg_ik(0.0, -(NOMINAL_HEIGHT - FOOT_RADIUS))
    return np.tile([float(hip), float(knee)], 4)


DEFAULT_POSE = _default_pose()
JOINT_ACTION_SCALE = 0.6  # rad per unit of a joint-target action (ParkourJoint-v0, Walk-v0)


def joint_action_from_targets(targets: np.ndarray, action_scale: float = JOINT_ACTION_SCALE) -> np.ndarray:
    """The joint-target action (offsets from DEFAULT_POSE in units of ``action_scale`` rad,
    clipped to [-1, 1], float32) that reproduces joint targets in rad."""
    return np.clip((np.asarray(targets) - DEFAULT_POSE) / action_scale, -1.0, 1.0).astype(np.float32)


@dataclass
class RobotState:
    """What a gait may read each control step (all from the simulator, body frame unless noted).

    time: sim seconds since reset; joint_pos/joint_vel (8,) rad, rad/s in actuator order;
    lin_vel (3,) trunk velocity in the body frame, m/s; ang_vel (3,) body rates, rad/s;
    gravity (3,) unit gravity direction in the body frame (0, 0, -1 when level);
    foot_contact (4,) bool in LEGS order; height: trunk height above the ground under it, m;
    height_scan: readings of :mod:`awesomedog_gym.height_scan` (m), filled only for a gait
    that asks for them (its ``height_scan_pattern`` is not None), else None.
    """

    time: float
    joint_pos: np.ndarray
    joint_vel: np.ndarray
    lin_vel: np.ndarray
    ang_vel: np.ndarray
    gravity: np.ndarray
    foot_contact: np.ndarray
    height: float
    height_scan: np.ndarray | None = None


class RobotReader:
    """Reads a :class:`RobotState` from ``MjData`` with precomputed addresses (cheap per step)."""

    def __init__(self, model: mujoco.MjModel) -> None:
        self.model = model
        self.trunk = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "trunk")
        jids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in JOINT_NAMES]
        if min(jids) < 0:
            raise ValueError("model lacks the AwesomeDog joints " + ", ".join(JOINT_NAMES))
        self.qpos_adr = model.jnt_qposadr[jids]
        self.dof_adr = model.jnt_dofadr[jids]
        self.touch_adr = np.array(
            [model.sensor_adr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, f"{leg}_touch")] for leg in LEGS]
        )
        self.gyro_adr = model.sensor_adr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, "gyro")]
        # The same addresses as slices where they are consecutive (robot.xml's order): a slice and a
        # copy read them several times faster than fancy indexing.
        self._qpos_index, self._dof_index, self._touch_index = (
            _as_slice(self.qpos_adr),
            _as_slice(self.dof_adr),
            _as_slice(self.touch_adr),
        )

    def rotation(self, data: mujoco.MjData) -> np.ndarray:
        """Trunk rotation matrix, body -> world."""
        return data.xmat[self.trunk].reshape(3, 3)

    def read(self, data: mujoco.MjData, ground_height: float = 0.0, scanner: "HeightScanner | None" = None) -> RobotState:
        """The state; with ``scanner``, its ``height_scan`` read at the trunk's pose (else None)."""
        rot = data.xmat[self.trunk].reshape(3, 3)
        qpos, sensors = data.qpos, data.sensordata
        g = self.gyro_adr
        qvel = data.qvel
        return RobotState(  # positional, in the field order: time, joint_pos, joint_vel, lin_vel, ang_vel, gravity, ...
            float(data.time),
            qpos[self._qpos_index].copy(),
            qvel[self._dof_index].copy(),
            rot.T @ qvel[0:3],
            sensors[g : g + 3].copy(),
            -rot[2, :],
            sensors[self._touch_index] > 0.0,  # foot_contact
            float(qpos[2] - ground_height),  # height
            scanner.scan(qpos[0:3], rot) if scanner is not None else None,  # height_scan
        )


def _as_slice(index: np.ndarray) -> slice | np.ndarray:
    """``index`` as a slice if its entries are consecutive and increasing, else itself."""
    first = int(index[0])
    if np.array_equal(index, np.arange(first, first + len(index))):
        return slice(first, first + len(index))
    return index
