"""The dog's physics apart from any task, in the spirit of dm_control's ``Physics``/``Task`` split.

:class:`DogPhysics` holds one compiled world (``MjModel`` + ``MjData``) and gives the named
accessors every task needs, written once for Parkour-v0, ParkourJoint-v0, Walk-v0 (through
:class:`awesomedog_gym.envs.base.DogEnv`) and the gait harness :mod:`awesomedog_gym.gait_sim`:

- :meth:`DogPhysics.spawn`: the dog standing at a pose;
- :meth:`DogPhysics.step`: the checked physics step, with one divergence rule;
- :func:`has_fallen` / :meth:`DogPhysics.fallen`: the one fall rule;
- :meth:`DogPhysics.true_pose`: the noise-free trunk pose.

What a task does with them (its spawn pose and noise draws, observation, reward, episode end)
stays in the task. World frame: x east, y north, z up, metres; yaw rad, 0 along +x,
counter-clockwise positive.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from awesomedog_gym.robot import DEFAULT_POSE, NOMINAL_HEIGHT, RobotReader

#: The trunk centre's height over the ground under it (m) below which the dog has fallen.
#: The trunk is 0.13 m tall (half-height 0.065 m, robot.xml), so at 0.12 m its underside is
#: within 0.055 m of the ground, under a third of its 0.185 m clearance when standing at
#: NOMINAL_HEIGHT (0.25 m): the legs have folded or splayed; no gait stance comes that low.
FALL_HEIGHT = 0.12
#: The trunk's tilt from the vertical (the angle between its z axis and the world's; roll and
#: pitch together) beyond which the dog has fallen. Its legs swing in the sagittal planes only
#: (no hip abduction, robot.xml), so tilted past 60 degrees the lower legs' feet are pressed
#: against the ground sideways and the upper ones are off it: it cannot get its feet back under
#: the trunk. Walking tilts it far less (the steepest terrain is 20 degrees, Walk-v0's
#: ``max_slope_deg`` limit; the trot pitches by under 15 degrees).
MAX_TILT_DEG = 60.0
MAX_TILT_COS = math.cos(math.radians(MAX_TILT_DEG))

_DIVERGENCE_WARNINGS = np.array(
    [int(mujoco.mjtWarning.mjWARN_BADQPOS), int(mujoco.mjtWarning.mjWARN_BADQVEL), int(mujoco.mjtWarning.mjWARN_BADQACC)]
)
# The three are consecutive in mjtWarning: a slice of the counters reads them without fancy indexing.
_DIVERGENCE_SLICE = slice(int(_DIVERGENCE_WARNINGS.min()), int(_DIVERGENCE_WARNINGS.max()) + 1)
assert _DIVERGENCE_SLICE.stop - _DIVERGENCE_SLICE.start == len(_DIVERGENCE_WARNINGS)


def yaw_quat(yaw: float) -> np.ndarray:
    """(w, x, y, z) of a turn by ``yaw`` rad about +z."""
    return np.array([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])


def yaw_of(quat: np.ndarray) -> float:
    """Yaw (rad) of a (w, x, y, z) quaternion."""
    w, x, y, z = quat
    return math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def has_fallen(height: float, rotation: np.ndarray, fall_height: float = FALL_HEIGHT) -> bool:
    """The fall rule: the trunk centre lower than ``fall_height`` m over the ground under it, or
    the trunk tilted more than :data:`MAX_TILT_DEG` from the vertical (``rotation``: trunk body ->
    world, whose [2, 2] entry is the cosine of the tilt)."""
    return bool(height < fall_height or rotation[2, 2] < MAX_TILT_COS)


class DogPhysics:
    """One compiled world of the dog: the model, its data and named accessors (see the module docstring).

    ``reader``: a :class:`~awesomedog_gym.robot.RobotReader` of ``model`` to share (one is made
    if not given); ``data``: the ``MjData`` to drive (a new one if not given).
    """

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData | None = None, reader: RobotReader | None = None) -> None:
        self.model = model
        self.data = mujoco.MjData(model) if data is None else data
        self.reader = RobotReader(model) if reader is None else reader
        root = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "root")
        if root < 0:
            raise ValueError("model lacks the AwesomeDog's free joint 'root'")
        self.root_qpos = int(model.jnt_qposadr[root])
        self.root_dof = int(model.jnt_dofadr[root])
        self._bind_views()

    def _bind_views(self) -> None:
        """Live views into the data, made once (the arrays of an ``MjData`` never move)."""
        self._divergence_counts = self.data.warning.number[_DIVERGENCE_SLICE]  # MuJoCo's bad qpos/qvel/qacc counters
        self._qpos, self._qvel = self.data.qpos, self.data.qvel
        self._trunk_rotation = self.reader.rotation(self.data)  # (3, 3) view of the trunk's xmat

    # ------------------------------------------------------------------ state
    def spawn(
        self, x: float, y: float, yaw: float, ground: float, joint_pos: np.ndarray | None = None, height: float = NOMINAL_HEIGHT
    ) -> None:
        """Reset the data and stand the dog at (x, y), heading ``yaw`` (rad), its trunk centre
        ``height`` m over ``ground`` (the ground height under it, m), level and at rest; joints
        at ``joint_pos`` (rad, actuator order; default :data:`~awesomedog_gym.robot.DEFAULT_POSE`),
        position targets at DEFAULT_POSE."""
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        r = self.root_qpos
        d.qpos[r : r + 3] = (x, y, height + ground)
        d.qpos[r + 3 : r + 7] = (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))
        d.qpos[self.reader.qpos_adr] = DEFAULT_POSE if joint_pos is None else joint_pos
        d.ctrl[:] = DEFAULT_POSE
        mujoco.mj_forward(m, d)

    def step(self, nstep: int) -> bool:
        """Advance ``nstep`` physics steps; True if the physics diverged.

        The divergence rule: MuJoCo reset the data during the step (it does, and warns, when a
        position, velocity or acceleration goes bad: its bad-qpos/qvel/qacc warning counters
        moved), or the state left is not finite. The data is then reset (so observations stay
        finite) with the clock where the ``nstep`` steps would have put it.
        """
        m, d = self.model, self.data
        counts = self._divergence_counts
        t_before = d.time
        if counts[0] or counts[1] or counts[2]:
            # Only an unchecked divergence leaves them set; MuJoCo counts a reset as 1 again, so
            # start from zero for the step to tell its own.
            counts[:] = 0
        mujoco.mj_step(m, d, nstep=nstep)
        if counts[0] or counts[1] or counts[2] or not self.state_finite():
            mujoco.mj_resetData(m, d)
            d.time = t_before + nstep * m.opt.timestep
            mujoco.mj_forward(m, d)
            return True
        return False

    def state_finite(self) -> bool:
        """Whether ``qpos`` and ``qvel`` are finite: their dot products with themselves are, for every
        state below 1e154 in magnitude (MuJoCo resets any beyond 1e10 at the next step's check)."""
        qpos, qvel = self._qpos, self._qvel
        return math.isfinite(float(qpos.dot(qpos)) + float(qvel.dot(qvel)))

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        for view in (
            "_divergence_counts",
            "_qpos",
            "_qvel",
            "_trunk_rotation",
        ):  # views into the data: rebuilt on the copy's own data
            del state[view]
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._bind_views()

    # -------------------------------------------------------------- accessors
    def trunk_rotation(self) -> np.ndarray:
        """(3, 3) trunk rotation, body -> world (a view of the data)."""
        return self.reader.rotation(self.data)

    def trunk_xy(self) -> np.ndarray:
        """(2,) trunk centre (x, y), world, m (a copy)."""
        r = self.root_qpos
        return self._qpos[r : r + 2].copy()

    def true_pose(self) -> np.ndarray:
        """Noise-free (x, y, z, yaw) of the trunk: world frame, m and rad."""
        r = self.root_qpos
        x, y, z, w, qx, qy, qz = self._qpos[r : r + 7].tolist()
        return np.array((x, y, z, math.atan2(2 * (w * qz + qx * qy), 1 - 2 * (qy * qy + qz * qz))))

    def fallen(self, height: float, fall_height: float = FALL_HEIGHT) -> bool:
        """:func:`has_fallen` for the trunk now, ``height`` m over the ground under it."""
        return has_fallen(height, self._trunk_rotation, fall_height)
