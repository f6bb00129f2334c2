"""Pictures of an expert lap: a top-down plot and a video with the original's rviz markers.

``plot_lap``: map 1 and map 2 side by side with the true cones and obstacle outlines, the
path plans (a few, faded) and the driven trajectory coloured by FSM state.
``LapRecorder``: renders the env from a chase camera with the current plan (green), the
driven trajectory (blue) and the current target (red) drawn into the 3D scene.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from awesomedog_gym.experts.state_machine import State

STATE_COLOURS = {
    State.SET_YAW: "tab:purple",
    State.END: "black",
    State.INITIAL: "tab:gray",
    State.FOLLOW_PATH: "tab:blue",
    State.UPSTAIR: "tab:red",
    State.DOWN_STAIR: "tab:orange",
    State.SLOPE: "tab:green",
}


def _draw_track(ax, track) -> None:
    from matplotlib.patches import Polygon

    for b in track.boxes:
        ax.add_patch(Polygon(b.corners(), fill=False, ec="saddlebrown", lw=1.2))
    for r in track.ramps:
        ax.add_patch(Polygon(r.corners(), fill=False, ec="darkgreen", lw=1.2, ls="--"))
    ax.scatter(
        track.cones[:, 0],
        track.cones[:, 1],
        s=14,
        marker="^",
        facecolors="none",
        edgecolors="orangered",
        lw=0.8,
        label="cones (truth)",
    )
    f = track.finish
    ax.plot([f.start[0], f.end[0]], [f.start[1], f.end[1]], "k-", lw=2)


def plot_lap(expert: Any, path: str | Path, max_plans: int = 6) -> Path:
    """Write the top-down lap figure of ``expert`` (after a lap) to ``path`` (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    tel = expert.telemetry
    track = expert.track
    fig, axes = plt.subplots(1, 2, figsize=(13, 7.5), constrained_layout=True)
    for ax, grid, title in (
        (axes[0], expert.map1, "map 1 (planning: cones)"),
        (axes[1], expert.map2, "map 2 (ground filtered: step, slope, stair)"),
    ):
        g = grid
        extent = (g.origin[0], g.origin[0] + g.width * g.resolution, g.origin[1], g.origin[1] + g.height * g.resolution)
        ax.imshow(g.to_rgb(), extent=extent, interpolation="nearest")
        _draw_track(ax, track)
        plans = tel.plans[:: max(1, len(tel.plans) // max_plans)][:max_plans]
        for k, p in enumerate(plans):
            ax.plot(p[:, 0], p[:, 1], "-", color="limegreen", alpha=0.25 + 0.6 * (k + 1) / max(1, len(plans)), lw=1)
        if tel.positions:
            pos = np.asarray(tel.positions)
            states = np.asarray(tel.states)
            for st, colour in STATE_COLOURS.items():
                m = states == int(st)
                if m.any():
                    ax.scatter(pos[m, 0], pos[m, 1], s=3, color=colour)
        for dx, dy, _name in tel.detections:
            ax.plot(dx, dy, "kx", ms=8)
        ax.set_title(title)
        ax.set_xlabel("x east [m]")
        ax.set_ylabel("y north [m]")
        ax.set_xlim(track.bounds.x_min, track.bounds.x_max)
        ax.set_ylim(track.bounds.y_min, track.bounds.y_max)
        ax.set_aspect("equal")
    handles = [Line2D([], [], marker="o", ls="", color=c, label=s.name) for s, c in STATE_COLOURS.items()]
    handles += [
        Line2D([], [], color="limegreen", label="plans"),
        Line2D([], [], marker="^", ls="", mfc="none", color="orangered", label="cones (truth)"),
        Line2D([], [], marker="x", ls="", color="k", label="detections"),
    ]
    axes[1].legend(handles=handles, loc="lower right", fontsize=8)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


class LapRecorder:
    """Collects frames of a lap with the plan, the trajectory and the target drawn in; ``save`` writes MP4."""

    def __init__(
        self, env: Any, expert: Any, every: int = 2, width: int = 640, height: int = 480, camera: str = "follow"
    ) -> None:
        import mujoco

        self.env = env.unwrapped
        self.expert = expert
        self.every = max(1, int(every))
        self.renderer = mujoco.Renderer(self.env.model, height, width)
        self.camera = camera
        self.frames: list[np.ndarray] = []
        self.trail: list[np.ndarray] = []
        self._n = 0

    def on_step(self, obs: dict[str, np.ndarray], action: np.ndarray, info: dict[str, Any]) -> None:
        self.trail.append(np.asarray(info["true_pose"][:3], dtype=float))
        self._n += 1
        if self._n % self.every:
            return
        import mujoco

        r = self.renderer
        r.update_scene(self.env.data, camera=self.camera)
        scene = r.scene
        plan = getattr(self.expert, "plan", None)
        if plan is not None and plan.found:
            pts = plan.path[::3]
            self._polyline(scene, np.column_stack([pts, np.full(len(pts), 0.03)]), (0.1, 0.9, 0.2, 1.0))
        trail = np.asarray(self.trail[::5])
        if len(trail) > 1:
            self._polyline(scene, np.column_stack([trail[:, :2], np.full(len(trail), 0.04)]), (0.2, 0.4, 1.0, 1.0))
        tel = getattr(self.expert, "telemetry", None)
        if tel is not None and tel.targets and np.isfinite(tel.targets[-1][0]) and scene.ngeom < scene.maxgeom:
            g = scene.geoms[scene.ngeom]
            mujoco.mjv_initGeom(
                g,
                mujoco.mjtGeom.mjGEOM_SPHERE,
                np.array([0.05, 0, 0]),
                np.array([*tel.targets[-1], 0.1]),
                np.eye(3).ravel(),
                np.array([1.0, 0.1, 0.1, 1.0], dtype=np.float32),
            )
            scene.ngeom += 1
        self.frames.append(r.render().copy())

    @staticmethod
    def _polyline(scene: Any, pts: np.ndarray, rgba: tuple[float, float, float, float]) -> None:
        import mujoco

        colour = np.array(rgba, dtype=np.float32)
        for a, b in zip(pts[:-1], pts[1:]):
            if scene.ngeom >= scene.maxgeom:
                return
            g = scene.geoms[scene.ngeom]
            mujoco.mjv_initGeom(g, mujoco.mjtGeom.mjGEOM_CAPSULE, np.zeros(3), np.zeros(3), np.eye(3).ravel(), colour)
            mujoco.mjv_connector(g, mujoco.mjtGeom.mjGEOM_CAPSULE, 0.012, a, b)
            scene.ngeom += 1

    def save(self, path: str | Path, fps: int | None = None) -> Path:
        """Write the frames as MP4 (needs the ``video`` extra: imageio and imageio-ffmpeg)."""
        try:
            import imageio.v2 as imageio
        except ImportError as exc:
            raise ImportError('writing video needs imageio: pip install "awesomedog-gym[video]"') from exc
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        fps = fps or max(1, int(round(1.0 / (self.env.dt * self.every))))
        tmp = path.with_name(path.stem + ".tmp" + path.suffix)
        imageio.mimwrite(tmp, self.frames, fps=fps, macro_block_size=8)
        tmp.replace(path)
        self.renderer.close()
        return path
