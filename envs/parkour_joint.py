"""``AwesomeDog/ParkourJoint-v0``: the parkour task with joint targets as the action.

Everything (track, observation, reward, episode end, info, keywords) is as in
``AwesomeDog/Parkour-v0`` (:mod:`awesomedog_gym.envs.parkour`), except the action:

## Action space
``Box(-1, 1, (8,), float32)``: joint position targets as offsets from
:data:`awesomedog_gym.robot.DEFAULT_POSE`, ``target = DEFAULT_POSE + action_scale * action``
(``action_scale`` 0.6 rad by default), in actuator order FL_hip, FL_knee, FR_hip, FR_knee,
RL_hip, RL_knee, RR_hip, RR_knee, then clipped to the joint ranges. This is the interface
for learned gaits; :func:`joint_action_from_targets` maps a gait's targets back to it.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces

from awesomedog_gym.envs.parkour import ParkourEnv
from awesomedog_gym.errors import check_number
from awesomedog_gym.robot import (
    DEFAULT_POSE,
    N_JOINTS,
    joint_action_from_targets,  # noqa: F401  (re-exported: the action for given targets)
)
from awesomedog_gym.robot import JOINT_ACTION_SCALE as DEFAULT_ACTION_SCALE


class ParkourJointEnv(ParkourEnv):
    """Parkour with 8 joint-target offsets as the action (see the module docstring)."""

    action_kind = "joint"

    def __init__(self, *args: Any, action_scale: float = DEFAULT_ACTION_SCALE, **kwargs: Any) -> None:
        if kwargs.get("gait") is not None:
            raise ValueError("ParkourJoint-v0 takes joint targets; a gait belongs to the policy (e.g. ExpertPolicy(gait=...))")
        check_number("action_scale", action_scale, 0, above=True)
        self.action_scale = float(action_scale)
        super().__init__(*args, **kwargs)

    def _init_action(self, gait: Any) -> None:
        self.gait = None
        self.action_space = spaces.Box(-1.0, 1.0, (N_JOINTS,), dtype=np.float32)

    def _load_track(self, world: Any) -> None:
        super()._load_track(world)
        lo, hi = self.model.actuator_ctrlrange.T  # the robot's joint ranges (the same on every course)
        self._ctrl_low, self._ctrl_high = lo.copy(), hi.copy()

    def _control(self, action: np.ndarray) -> np.ndarray:
        return np.clip(DEFAULT_POSE + self.action_scale * action, self._ctrl_low, self._ctrl_high)

    def _reset_action(self) -> None:
        pass
