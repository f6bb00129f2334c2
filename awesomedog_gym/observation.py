"""Layout of the ``proprio`` observation, shared by the envs, the expert and the gaits.

``proprio`` (float32) = joint_pos (8, rad) | joint_vel (8, rad/s) | lin_vel (3, body
frame m/s, as a state estimator would give) | ang_vel (3, body rad/s) | gravity (3,
unit vector in the body frame) | foot_contact (4, 0/1, LEGS order) | height (1, trunk
height over the ground under it, m) | previous action (3 or 8).
"""

from __future__ import annotations

import numpy as np

from awesomedog_gym.robot import N_JOINTS, RobotState

_FIELDS = (
    ("joint_pos", N_JOINTS),
    ("joint_vel", N_JOINTS),
    ("lin_vel", 3),
    ("ang_vel", 3),
    ("gravity", 3),
    ("foot_contact", 4),
    ("height", 1),
)
SLICES: dict[str, slice] = {}
_start = 0
for _name, _n in _FIELDS:
    SLICES[_name] = slice(_start, _start + _n)
    _start += _n
STATE_DIM = _start  # proprio length before the previous action


def proprio_dim(action_dim: int) -> int:
    return STATE_DIM + action_dim


def pack_proprio(state: RobotState, prev_action: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """The ``proprio`` vector of a state and the previous action."""
    if out is None:
        out = np.empty(STATE_DIM + len(prev_action), dtype=np.float32)
    out[SLICES["joint_pos"]] = state.joint_pos
    out[SLICES["joint_vel"]] = state.joint_vel
    out[SLICES["lin_vel"]] = state.lin_vel
    out[SLICES["ang_vel"]] = state.ang_vel
    out[SLICES["gravity"]] = state.gravity
    out[SLICES["foot_contact"]] = state.foot_contact
    out[STATE_DIM - 1] = state.height
    out[STATE_DIM:] = prev_action
    return out


def unpack_proprio(proprio: np.ndarray, time: float) -> RobotState:
    """A :class:`RobotState` from a ``proprio`` vector (``time``: sim seconds since reset)."""
    p = np.asarray(proprio, dtype=float)
    return RobotState(
        time=float(time),
        joint_pos=p[SLICES["joint_pos"]].copy(),
        joint_vel=p[SLICES["joint_vel"]].copy(),
        lin_vel=p[SLICES["lin_vel"]].copy(),
        ang_vel=p[SLICES["ang_vel"]].copy(),
        gravity=p[SLICES["gravity"]].copy(),
        foot_contact=p[SLICES["foot_contact"]] > 0.5,
        height=float(p[STATE_DIM - 1]),
    )
