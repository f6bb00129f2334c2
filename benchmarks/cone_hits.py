"""Which cones the laps hit: a tally over the lap JSONs that ``awesomedog evaluate --json`` writes
(each episode's ``extra.cones_hit_xy``, world x, y in metres). Prints the cones by how often
they were hit and, with ``--plot``, a top-down PNG of the course with the hit cones sized by count.

    .venv/bin/python benchmarks/cone_hits.py docs/experiments/*/*.json [--plot cone_hits.png]

Files without per-cone positions (written before the field existed) are counted only where
none of their laps hit a cone; the others are named and skipped, so the tally covers laps whose
hits are all known.
"""

from __future__ import annotations

import argparse
from collections import Counter

from awesomedog_gym.metrics import read_json


def tally(paths: list[str]) -> tuple[Counter, int, list[str]]:
    """(hits per cone (x, y), laps counted, files skipped for hits without positions)."""
    hits: Counter = Counter()
    laps = 0
    skipped = []
    for p in paths:
        try:
            laps_file = read_json(p)
        except ValueError as exc:
            raise SystemExit(f"cone_hits: {exc}") from None
        if laps_file is None:
            continue  # not a lap results file (e.g. a training evaluation)
        episodes = laps_file[1]
        if any(e.get("cones_hit", 0) and "cones_hit_xy" not in e.get("extra", {}) for e in episodes):
            skipped.append(p)
            continue
        laps += len(episodes)
        for e in episodes:
            hits.update(tuple(xy) for xy in e.get("extra", {}).get("cones_hit_xy", []))
    return hits, laps, skipped


def plot(hits: Counter, path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from awesomedog_gym.track import Track

    track = Track.load("course")
    fig, ax = plt.subplots(figsize=(7, 7), constrained_layout=True)
    ax.scatter(track.cones[:, 0], track.cones[:, 1], s=10, marker="^", color="0.6", label="cones")
    if hits:
        xy = list(hits)
        n = [hits[k] for k in xy]
        sc = ax.scatter(
            [p[0] for p in xy], [p[1] for p in xy], s=[40 + 25 * k for k in n], c=n, cmap="Reds", edgecolors="k", zorder=3
        )
        fig.colorbar(sc, ax=ax, label="laps that hit it")
    ax.set_aspect("equal")
    ax.set_xlabel("x east [m]")
    ax.set_ylabel("y north [m]")
    ax.set_title("cones hit")
    ax.grid(alpha=0.3)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    print(f"wrote {path}")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("json", nargs="+", help="lap results written by `awesomedog evaluate --json`")
    p.add_argument("--plot", default=None, help="write a top-down PNG of the hit cones")
    args = p.parse_args()
    hits, laps, skipped = tally(args.json)
    if skipped:
        shown = ", ".join(skipped[:3]) + (f" and {len(skipped) - 3} more" if len(skipped) > 3 else "")
        print(
            f"skipped {len(skipped)} file(s) whose laps hit cones without naming them (written before extra.cones_hit_xy): {shown}"
        )
    total = sum(hits.values())
    print(f"{laps} laps, {total} cone hits")
    print("| cone x m | cone y m | hits | share |")
    print("|---:|---:|---:|---:|")
    for (x, y), n in hits.most_common():
        print(f"| {x:.3f} | {y:.3f} | {n} | {n / total:.0%} |")
    if args.plot:
        plot(hits, args.plot)


if __name__ == "__main__":
    main()
