"""AwesomeDog Gym: a MuJoCo quadruped on a cone-lined parkour, a classical autonomy stack as
the expert, and tools to train and compare reinforcement-learning agents.

Importing the package registers the Gymnasium environments:

- ``AwesomeDog/Parkour-v0``: action = gait command (speed, turn, amplitude);
- ``AwesomeDog/ParkourJoint-v0``: action = 8 joint-target offsets in [-1, 1];
- ``AwesomeDog/Walk-v0``: command tracking on random terrain, for learning gaits.

It also sets numpy's and scipy's OpenBLAS to one thread unless ``OPENBLAS_NUM_THREADS`` is set
(:mod:`awesomedog_gym.blas_threads`: its idle threads spin on the cores the package's own
threads need).
"""

from __future__ import annotations

from gymnasium.envs.registration import register, registry

from awesomedog_gym.blas_threads import limit_openblas_threads

__version__ = "0.1.0"

PARKOUR_ENV_ID = "AwesomeDog/Parkour-v0"
PARKOUR_JOINT_ENV_ID = "AwesomeDog/ParkourJoint-v0"
WALK_ENV_ID = "AwesomeDog/Walk-v0"
LAP_LIMIT_STEPS = 9000  # 180 s of sim time at 50 Hz
WALK_LIMIT_STEPS = 1000  # 20 s of command tracking

#: Every env of the package: id -> (entry point, native vector entry point, max_episode_steps).
#: The one place they are registered; ``gym.make_vec(id, num_envs=N)`` builds the native vector env
#: (:mod:`awesomedog_gym.envs.vector`), ``vectorization_mode="sync"`` a ``SyncVectorEnv``.
_ENVS = {
    PARKOUR_ENV_ID: ("awesomedog_gym.envs.parkour:ParkourEnv", "awesomedog_gym.envs.vector:parkour_vector", LAP_LIMIT_STEPS),
    PARKOUR_JOINT_ENV_ID: (
        "awesomedog_gym.envs.parkour_joint:ParkourJointEnv",
        "awesomedog_gym.envs.vector:parkour_joint_vector",
        LAP_LIMIT_STEPS,
    ),
    WALK_ENV_ID: ("awesomedog_gym.envs.walk:WalkEnv", "awesomedog_gym.envs.vector:walk_vector", WALK_LIMIT_STEPS),
}

for _env_id, (_entry_point, _vector_entry_point, _limit) in _ENVS.items():
    if _env_id not in registry:
        register(id=_env_id, entry_point=_entry_point, vector_entry_point=_vector_entry_point, max_episode_steps=_limit)

limit_openblas_threads()
