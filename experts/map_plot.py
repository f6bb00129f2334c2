"""Top-down plot of the expert's two maps with the true course drawn over them.

Uses matplotlib's object API with the Agg canvas (no pyplot, no global backend change),
so it works headless and from worker processes. World frame: x east, y north, metres;
north is up in the figure.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Union

import numpy as np

from awesomedog_gym.experts.occupancy_grid import OccupancyGrid
from awesomedog_gym.track import Track


def _as_paths(paths) -> list[tuple[str, np.ndarray]]:
    if paths is None:
        return []
    if isinstance(paths, Mapping):
        items = list(paths.items())
    elif isinstance(paths, np.ndarray) and paths.ndim == 2:
        items = [("path", paths)]
    else:
        items = [(f"path {i}", p) for i, p in enumerate(paths)]
    out = []
    for name, p in items:
        arr = np.asarray(p, dtype=float)
        if arr.ndim != 2 or arr.shape[1] < 2:
            raise ValueError(f"path {name!r} must be an (N, 2) array of world x, y, got shape {arr.shape}")
        out.append((str(name), arr[:, :2]))
    return out


PathsLike = Union[Mapping[str, np.ndarray], Sequence[np.ndarray], np.ndarray, None]


def plot_maps(
    map1: OccupancyGrid,
    map2: OccupancyGrid,
    track: Track,
    path_png: str | Path,
    trajectory: np.ndarray | None = None,
    paths: PathsLike = None,
    titles: tuple[str, str] = ("map 1: z 0.15-5.0 m (planning)", "map 2: z 0.0-5.0 m, ground filtered (step/slope)"),
    dpi: int = 110,
) -> Path:
    """Draw ``map1`` and ``map2`` side by side with the track's cones, boxes and ramps over them.

    ``track``: a :class:`~awesomedog_gym.track.Track` (true cone positions, step/stair boxes,
    slope ramps, finish line). ``trajectory``: optional (N, >=2) driven positions (world x, y).
    ``paths``: optional planned paths, an (N, 2) array, a list of them or a ``{name: array}``
    mapping. Unknown cells are grey, free white, occupied black. Writes ``path_png``
    (parent folders created) and returns its path.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.patches import Polygon

    path_png = Path(path_png)
    path_list = _as_paths(paths)
    traj = None if trajectory is None else np.asarray(trajectory, dtype=float)
    if traj is not None and (traj.ndim != 2 or traj.shape[1] < 2):
        raise ValueError(f"trajectory must be an (N, 2) array of world x, y, got shape {traj.shape}")

    b = track.bounds
    aspect = (b.y_max - b.y_min) / max(b.x_max - b.x_min, 1e-9)
    fig = Figure(figsize=(12, min(12, 6 * aspect * 0.9 + 1.0)), dpi=dpi)
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, 2, sharex=True, sharey=True)
    colours = ["tab:blue", "tab:green", "tab:purple", "tab:cyan", "tab:olive"]
    for ax, grid, title in zip(axes, (map1, map2), titles):
        x0, y0 = grid.origin
        extent = (x0, x0 + grid.width * grid.resolution, y0, y0 + grid.height * grid.resolution)
        ax.imshow(grid.to_rgb(), extent=extent, origin="upper", interpolation="nearest")
        for box in track.boxes:
            ax.add_patch(
                Polygon(
                    box.corners(),
                    fill=False,
                    edgecolor="tab:red",
                    linewidth=1.2,
                    label=f"box ({box.height:.3f} m)" if box is track.boxes[0] else None,
                )
            )
        for ramp in track.ramps:
            ax.add_patch(
                Polygon(
                    ramp.corners(),
                    fill=False,
                    edgecolor="tab:pink",
                    linewidth=1.2,
                    linestyle="--",
                    label="ramp" if ramp is track.ramps[0] else None,
                )
            )
        cones = np.asarray(track.cones)
        if len(cones):
            ax.scatter(
                cones[:, 0], cones[:, 1], s=10, facecolors="none", edgecolors="tab:orange", linewidths=0.8, label="cones (true)"
            )
        f = track.finish
        ax.plot([f.start[0], f.end[0]], [f.start[1], f.end[1]], color="tab:red", linewidth=2.0, label="finish")
        if traj is not None and len(traj):
            ax.plot(traj[:, 0], traj[:, 1], color="tab:brown", linewidth=1.2, label="trajectory")
        for i, (name, p) in enumerate(path_list):
            ax.plot(p[:, 0], p[:, 1], color=colours[i % len(colours)], linewidth=1.2, label=name)
        ax.set_title(title, fontsize=10)
        ax.set_xlabel("x east (m)")
        ax.set_xlim(b.x_min, b.x_max)
        ax.set_ylim(b.y_min, b.y_max)
        ax.set_aspect("equal")
    axes[0].set_ylabel("y north (m)")
    axes[1].legend(loc="upper right", fontsize=7, framealpha=0.8)
    fig.tight_layout()
    path_png.parent.mkdir(parents=True, exist_ok=True)
    tmp = path_png.with_name(path_png.stem + ".tmp" + path_png.suffix)
    fig.savefig(tmp, format=path_png.suffix.lstrip(".") or "png")
    tmp.replace(path_png)
    return path_png
