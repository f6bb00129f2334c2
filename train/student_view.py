"""A depth student's view of Parkour-v0 while the expert labels it (``bc-depth`` / ``dagger-depth``).

:class:`StudentView` wraps a Parkour-v0 built for the expert (its camera: 120 x 90 every 10 steps)
and gives the student ``{key: obs[key] for key in keys}`` plus ``depth``: a small image from a second
ray-cast camera on the same head mount (:class:`awesomedog_gym.sensors.DepthCamera` at the student's
resolution, cast every step). The expert's own observation goes to ``info["teacher_observation"]``
(:mod:`awesomedog_gym.train.imitation`). A Parkour-v0 made with ``depth=depth_size, depth_every=1``
gives the student the same observation (the same camera, resolution and rate: tested), so the trained
student runs on the plain env (:func:`student_env_kwargs`), without this wrapper or the expert.

With ``depth_size=None`` the student gets no camera of its own, only ``keys`` (e.g. ``proprio`` and the
privileged ``scan``: the warm start of ``ppo-scan``, :mod:`awesomedog_gym.train.parkour_trainer`).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from awesomedog_gym.sensors import DepthCamera
from awesomedog_gym.train.imitation import TEACHER_OBSERVATION

#: The student's depth image (width, height) in pixels: 32 x 24 = 768 values, a quarter of the expert's
#: 120 x 90 per side, coarse but enough to see a cone (0.145 m wide) as 1-2 pixels at 2 m.
STUDENT_DEPTH_SIZE = (32, 24)
#: What the depth student reads besides its depth image: proprioception, the pose, and the route ahead
#: (``observe_route``: the course's centre line 0.5-4 m on, the route knowledge the expert plans with;
#: without it a student on a new course cannot tell which way the course turns beyond its camera).
STUDENT_KEYS = ("proprio", "pose", "route")


def student_env_kwargs(depth_size: tuple[int, int] = STUDENT_DEPTH_SIZE, keys: tuple[str, ...] = STUDENT_KEYS) -> dict[str, Any]:
    """The Parkour-v0 keywords that give a student trained with this depth size and these keys its observation."""
    kwargs: dict[str, Any] = {"depth": tuple(int(v) for v in depth_size), "depth_every": 1}
    if "route" in keys:
        kwargs["observe_route"] = True
    return kwargs


class StudentView(gym.Wrapper):
    """The student's observation of a Parkour-v0 built for the expert (see the module docstring)."""

    def __init__(
        self, env: gym.Env, keys: tuple[str, ...] = STUDENT_KEYS, depth_size: tuple[int, int] | None = STUDENT_DEPTH_SIZE
    ):
        super().__init__(env)
        unknown = sorted(set(keys) - set(env.observation_space.spaces) - {"depth"})
        if unknown:
            raise ValueError(f"student keys {unknown} are not in the env's observation {sorted(env.observation_space.spaces)}")
        self.keys = tuple(k for k in keys if k != "depth")
        spaces = {k: env.observation_space.spaces[k] for k in self.keys}
        self.camera: DepthCamera | None = None
        if depth_size is not None:
            w, h = int(depth_size[0]), int(depth_size[1])
            self.camera = DepthCamera(env.unwrapped.model, "depth_camera", w, h)
            spaces["depth"] = gym.spaces.Box(0.0, self.camera.intrinsics.max_range, (h, w), np.float32)
        self.observation_space = gym.spaces.Dict(spaces)

    def _student(self, obs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        out = {k: obs[k] for k in self.keys}
        if self.camera is not None:
            model = self.env.unwrapped.model
            if self.camera.model is not model:  # the env changed course at reset
                self.camera.bind(model)
            out["depth"] = self.camera.render(self.env.unwrapped.data)
        return out

    def reset(self, **kwargs: Any):
        obs, info = self.env.reset(**kwargs)
        return self._student(obs), {**info, TEACHER_OBSERVATION: obs}

    def step(self, action: Any):
        obs, reward, terminated, truncated, info = self.env.step(action)
        return self._student(obs), reward, terminated, truncated, {**info, TEACHER_OBSERVATION: obs}
