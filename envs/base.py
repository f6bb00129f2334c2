"""What the dog's envs share: one base for Parkour-v0, ParkourJoint-v0 and Walk-v0.

In the spirit of dm_control's ``Physics``/``Task`` split: the physics (spawn, the checked
step with its divergence rule, the fall rule, the true pose) is
:class:`awesomedog_gym.physics.DogPhysics`, the same object the gait harness uses; this base
holds the env's current one (``self.physics``; a task may swap it when it changes course or
terrain) and runs the Gymnasium loop around the task's hooks, so the loop, the action check,
the physics step, the fall rule and rendering are written once:

``reset``: ``Env.reset`` (seeds ``np_random``) -> ``_initialize_episode(options)`` (the task
draws its episode and spawns the dog) -> ``_observation()``, ``_info(physics_error=False)``.

``step``: ``_validate(action)`` (shape and finiteness checked, clipped to the action box) ->
``data.ctrl = _control(action)`` -> ``physics.step(frame_skip)`` -> ``_task_step(action,
physics_error)`` (the task's bookkeeping, reward, episode end, observation and info).

Rendering (``render_mode`` ``human``, ``rgb_array``, ``depth_array``; ``width``, ``height``,
``camera_name``) is :class:`awesomedog_gym.rendering.LazyRenderer` on the current physics.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np

from awesomedog_gym.clipping import clip
from awesomedog_gym.physics import DogPhysics
from awesomedog_gym.rendering import RENDER_MODES, LazyRenderer, check_view


class DogEnv(gym.Env):
    """The loop, physics, fall rule and rendering of the dog's envs (see the module docstring).

    A task calls :meth:`_init_dog` in its constructor, sets ``self.physics`` (and again
    whenever it swaps worlds), ``self.action_space`` and then :meth:`_init_action_box`,
    :meth:`_init_control_rate` and :meth:`_check_view`, and implements the hooks.
    """

    metadata = {"render_modes": RENDER_MODES, "render_fps": 50}
    physics: DogPhysics

    def _init_dog(
        self, render_mode: str | None, width: int, height: int, camera_name: str, frame_skip: int, fall_height: float
    ) -> None:
        """The shared settings: rendering, physics steps per action and the fall height (m)."""
        self.render_mode = render_mode
        self.width, self.height, self.camera_name = width, height, camera_name
        self._render = LazyRenderer(render_mode, width, height, camera_name)
        self.frame_skip = int(frame_skip)
        self.fall_height = float(fall_height)
        self._steps = 0

    def _init_action_box(self) -> None:
        """Cache the action box's bounds as float64 for :meth:`_validate` (after ``action_space`` is set)."""
        self._act_low = self.action_space.low.astype(np.float64)
        self._act_high = self.action_space.high.astype(np.float64)
        self._act_shape = tuple(self.action_space.shape)
        self._act_bounds = list(zip(self._act_low.tolist(), self._act_high.tolist()))  # per entry, for a 1-D box

    def _init_control_rate(self) -> None:
        """``dt`` (s per action) and the render rate, from the physics' timestep and ``frame_skip``."""
        self.dt = self.physics.model.opt.timestep * self.frame_skip
        self.metadata = {**self.metadata, "render_fps": int(round(1.0 / self.dt))}

    def _check_view(self) -> None:
        """Refuse a ``width`` x ``height`` the framebuffer cannot hold or a ``camera_name`` the model
        lacks (:func:`~awesomedog_gym.rendering.check_view`), once the physics is set."""
        check_view(self.physics.model, self.width, self.height, self.camera_name)

    @property
    def model(self) -> mujoco.MjModel:
        return self.physics.model

    @property
    def data(self) -> mujoco.MjData:
        return self.physics.data

    # ------------------------------------------------------------- gym API
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        self._initialize_episode(options)
        obs = self._observation()
        info = self._info(physics_error=False)
        if self.render_mode == "human":
            self.render()
        return obs, info

    def step(self, action: Any):
        a = self._validate(action)
        self.physics.data.ctrl[:] = self._control(a)
        physics_error = self.physics.step(self.frame_skip)
        self._steps += 1
        obs, reward, terminated, info = self._task_step(a, physics_error)
        if self.render_mode == "human":
            self.render()
        return obs, float(reward), bool(terminated), False, info

    def _validate(self, action: Any) -> np.ndarray:
        """The action as float64, clipped to the action box; a wrong shape or a NaN/inf raises ``ValueError``."""
        a = np.asarray(action, dtype=np.float64)
        if a.shape != self._act_shape:
            raise ValueError(f"action must have shape {self.action_space.shape}, got {a.shape}")
        values = a.tolist()
        if a.ndim != 1:  # not one of the dog's boxes: the array path
            if not np.isfinite(a).all():
                raise ValueError(f"action must be finite, got {values}")
            return clip(a, self._act_low, self._act_high)
        if not all(map(math.isfinite, values)):
            raise ValueError(f"action must be finite, got {values}")
        # clip as np.minimum(np.maximum(a, low), high) does, entry by entry on Python floats (cheaper for 3-8 entries)
        return np.array([lo if v < lo else (hi if v > hi else v) for v, (lo, hi) in zip(values, self._act_bounds)])

    def _fell(self, height: float, physics_error: bool) -> bool:
        """The fall rule (:func:`awesomedog_gym.physics.has_fallen`) with this env's ``fall_height``;
        never on a physics error (the state was reset)."""
        return (not physics_error) and self.physics.fallen(height, self.fall_height)

    def true_pose(self) -> np.ndarray:
        """Noise-free (x, y, z, yaw) of the trunk, world frame (m, rad)."""
        return self.physics.true_pose()

    # ------------------------------------------------------------ the task
    def _initialize_episode(self, options: dict[str, Any] | None) -> None:
        """Draw the episode (from ``np_random``) and spawn the dog (``physics.spawn``)."""
        raise NotImplementedError

    def _control(self, action: np.ndarray) -> np.ndarray:
        """The position targets (rad, actuator order) for a validated action."""
        raise NotImplementedError

    def _task_step(self, action: np.ndarray, physics_error: bool) -> tuple[Any, float, bool, dict[str, Any]]:
        """After the physics step: ``(observation, reward, terminated, info)``."""
        raise NotImplementedError

    def _observation(self) -> Any:
        raise NotImplementedError

    def _info(self, physics_error: bool) -> dict[str, Any]:
        raise NotImplementedError

    # ------------------------------------------------------------ rendering
    def render(self):
        return self._render.render(self.physics.model, self.physics.data)

    def close(self) -> None:
        self._render.close()
