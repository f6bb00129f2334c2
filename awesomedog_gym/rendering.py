"""Lazy MuJoCo rendering for the envs: ``rgb_array``, ``depth_array`` and ``human``.

The OpenGL renderer and the passive viewer are created on the first ``render`` call (so an
env can be pickled into a subprocess vector env before it renders), re-created when the env
swaps its ``MjModel`` (Walk-v0 picks a terrain per episode), and never pickled.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import mujoco
import numpy as np

from awesomedog_gym.errors import UsageError, check_number

RENDER_MODES = ["human", "rgb_array", "depth_array"]


def check_view(model: mujoco.MjModel, width: Any, height: Any, camera_name: Any) -> None:
    """A :class:`~awesomedog_gym.errors.UsageError` unless ``width`` x ``height`` px fits the model's
    offscreen framebuffer and ``camera_name`` names one of its cameras (or is a camera index)."""
    check_number("width", width, 1, maximum=model.vis.global_.offwidth, integer=True)
    check_number("height", height, 1, maximum=model.vis.global_.offheight, integer=True)
    if isinstance(camera_name, str):
        if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera_name) < 0:
            names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_CAMERA, i) for i in range(model.ncam)]
            raise UsageError(
                f"camera_name {camera_name!r} is not a camera of the model; cameras: {', '.join(filter(None, names))}"
            )
    elif isinstance(camera_name, bool) or not isinstance(camera_name, int) or not -1 <= camera_name < model.ncam:
        raise UsageError(f"camera_name must be a camera's name or index (-1: the free camera), got {camera_name!r}")


class LazyRenderer:
    """Renders ``data`` of ``model`` from ``camera_name`` at ``width`` x ``height`` px."""

    def __init__(self, render_mode: str | None, width: int, height: int, camera_name: str) -> None:
        """The view is not checked here (no model yet): the envs call :func:`check_view` once they have one."""
        if render_mode is not None and render_mode not in RENDER_MODES:
            raise UsageError(f"render_mode must be one of {RENDER_MODES}, got {render_mode!r}")
        self.render_mode = render_mode
        self.width, self.height, self.camera_name = int(width), int(height), camera_name
        self._renderer: mujoco.Renderer | None = None
        self._viewer: Any = None
        self._model: mujoco.MjModel | None = None

    def render(self, model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray | None:
        """An RGB (H, W, 3) uint8 or depth (H, W) float image; None in ``human`` mode."""
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array' to gym.make")
            return None
        if self._model is not model:
            self.close()
            self._model = model
        if self.render_mode == "human":
            if self._viewer is None:
                from mujoco import viewer  # needs a display; imported only for human mode

                self._viewer = viewer.launch_passive(model, data)
            self._viewer.sync()
            return None
        if self._renderer is None:
            self._renderer = mujoco.Renderer(model, self.height, self.width)
        self._renderer.update_scene(data, camera=self.camera_name)
        if self.render_mode == "depth_array":
            self._renderer.enable_depth_rendering()
            img = self._renderer.render()
            self._renderer.disable_depth_rendering()
            return img
        return self._renderer.render()

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None
        self._model = None

    def __getstate__(self) -> dict[str, Any]:
        # OpenGL contexts and viewer windows cannot cross processes.
        state = self.__dict__.copy()
        state.update(_renderer=None, _viewer=None, _model=None)
        return state
