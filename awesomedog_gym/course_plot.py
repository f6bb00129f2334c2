"""Top-down picture of a track: cones, obstacles with their heights, route, start and finish.

World frame: x east (right), y north (up), metres.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from awesomedog_gym.track import Box, Track


def plot_course(track: Track, path: str | Path, title: str | None = None) -> Path:
    """Write a PNG of ``track`` seen from above to ``path`` (parent folders created)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Polygon

    b = track.bounds
    span_x, span_y = b.x_max - b.x_min, b.y_max - b.y_min
    scale = 9.0 / max(span_x, span_y)
    fig, ax = plt.subplots(figsize=(max(4.0, span_x * scale) + 1.5, max(4.0, span_y * scale)), dpi=110)
    tops = [bl.height if isinstance(bl, Box) else max(bl.height_start, bl.height_end) for bl in (*track.boxes, *track.ramps)]
    cmap = plt.get_cmap("YlOrBr")
    vmax = max(tops, default=0.1)
    for block, top in sorted(zip((*track.boxes, *track.ramps), tops), key=lambda bt: bt[1]):
        is_box = isinstance(block, Box)
        ax.add_patch(
            Polygon(
                block.corners(),
                closed=True,
                facecolor=cmap(0.25 + 0.75 * top / vmax),
                edgecolor="saddlebrown",
                linewidth=0.8,
                linestyle="-" if is_box else "--",
                zorder=1,
            )
        )
        cx, cy = block.center
        same_place = [t for bl, t in zip(track.boxes, tops) if is_box and np.allclose(bl.center, block.center)]
        if is_box and top < max(same_place):
            continue  # a lower stair tier: its height goes into the upper tier's label
        label = (
            " / ".join(f"{t * 100:.1f}" for t in sorted(same_place)) + " cm"
            if is_box
            else f"{abs(math.degrees(block.angle)):.0f}°"
        )
        ax.text(
            cx,
            cy,
            label,
            fontsize=7,
            ha="center",
            va="center",
            zorder=4,
            bbox=dict(boxstyle="round,pad=0.15", facecolor="white", alpha=0.7, linewidth=0),
        )
    cones = np.asarray(track.cones)
    if len(cones):
        ax.scatter(
            cones[:, 0],
            cones[:, 1],
            s=9,
            marker="o",
            color="darkorange",
            edgecolors="k",
            linewidths=0.3,
            zorder=3,
            label=f"cones ({len(cones)})",
        )
    route = track.centerline
    ax.plot(route[:, 0], route[:, 1], color="tab:blue", linewidth=1.0, linestyle=":", zorder=2, label="route")
    sp = track.spawn
    ax.annotate(
        "",
        xy=(sp.x + 0.5 * math.cos(sp.yaw), sp.y + 0.5 * math.sin(sp.yaw)),
        xytext=(sp.x, sp.y),
        arrowprops=dict(arrowstyle="-|>", color="tab:green", linewidth=2),
        zorder=5,
    )
    ax.plot([sp.x], [sp.y], "o", color="tab:green", zorder=5, label="start")
    f = track.finish
    ax.plot([f.start[0], f.end[0]], [f.start[1], f.end[1]], color="tab:red", linewidth=2.5, zorder=5, label="finish")
    ax.set_xlim(b.x_min, b.x_max)
    ax.set_ylim(b.y_min, b.y_max)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m, east)")
    ax.set_ylabel("y (m, north)")
    ax.grid(alpha=0.25)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
    ax.set_title(title or f"{track.name}: {track.centerline_length:.1f} m route", fontsize=10)
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    tmp = out.with_name(out.stem + ".tmp.png")
    fig.savefig(tmp)
    plt.close(fig)
    tmp.replace(out)
    return out
