"""Course generator: ``generate_course(seed, difficulty) -> Track``, deterministic per seed.

A course is a route of straight segments joined by turns, lined on both sides by cone
walls (cones ``CONE_SPACING`` apart, as on the original course), with obstacles on the
straight parts: single steps, humps (a ramp up and a ramp down) and two-tier stairs.
Every obstacle spans its corridor (the edge cones stand on it, as on the course), so it
must be climbed, not walked around. The difficulty levels' ranges are
:data:`DIFFICULTIES` (printed as a table by :func:`difficulty_table`); each range is
sampled uniformly. Every course returned has passed :func:`course_problems` (route clear
of cones for the dog's width, corridors that do not overlap, obstacles that span the
corridor on straight parts only, start and finish clear); a candidate that fails is
redrawn from the same random stream, so the result is still a function of the seed.

Where the limits come from:

- what the scripted gait climbs (generalisation.md, measured on a single block, straight
  approach): 4/4 to 0.09 m, about half at 0.10 m, none from 0.11 m: ``hard`` reaches
  :data:`CLIMB_LIMIT` (0.10 m) per rise and never more; the original course's 0.054 m step
  and 0.040 m upper tier sit inside ``easy``/``medium``;
- slopes (locomotion.md): 10 degrees up worked, 15 failed; the expert's SLOPE command
  (speed 0.6, amplitude 1.2) carried the dog over 12-degree humps of 0.4 m and 0.6 m ramps
  from 8 of 8 jittered starts (``benchmarks/hump_climb.py``): ``hard`` reaches
  :data:`SLOPE_LIMIT_DEG`; the course's hump is 10 degrees;
- corridors: the course's narrowest is about 0.78 m (the diagonal before the stair), its
  widest 1.77 m; turns on the course are 45 and 90 degrees;
- the dog: body 0.50 x 0.29 m, legs swinging 0.165 m out from the centre line
  (:data:`DOG_HALF_WIDTH` with the feet), length :data:`DOG_LENGTH`.

World frame: x east, y north, z up, metres; headings in rad, 0 along +x, CCW positive.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from awesomedog_gym.track import Bounds, Box, ConeShape, FinishLine, Pose2D, Ramp, Track, route_clearance

#: Cone spacing along each wall, m (course.md: 0.375 m along each edge).
CONE_SPACING = 0.375
#: Half the dog's width with its feet (legs swing 0.165 m out from the centre line, feet ~0.02 m), m.
DOG_HALF_WIDTH = 0.19
#: The dog's length nose to tail (body 0.50 m), m: a straight part must hold it settled between obstacles.
DOG_LENGTH = 0.5
#: The highest rise (step, or stair tier over the tier below) the scripted gait climbs (generalisation.md), m.
CLIMB_LIMIT = 0.10
#: The steepest ramp (locomotion.md: 10 degrees worked, 15 failed), degrees.
SLOPE_LIMIT_DEG = 12.0
#: How far a block reaches past each corridor edge, so that the edge cones stand on it (course: 0.23-0.25 m), m.
BLOCK_OVERHANG = 0.25
#: Straight run before the first obstacle of a segment and after its last one (about 3 dog lengths: time to align), m.
RUN_IN = 1.5
#: Straight run after a segment's last obstacle before the next turn, m.
RUN_OUT = 1.2
#: Straight gap between two obstacles of one segment (two dog lengths: the dog lands before the next), m.
OBSTACLE_GAP = 1.0
#: Finish line this far before the end of the last segment; the route runs on to the end, m.
FINISH_BEFORE_END = 1.0
#: The spawn this far into the first segment (the cone walls start at the segment's start, behind the dog), m.
SPAWN_INTO_SEGMENT = 0.5
#: Free space around the route between corridors that are not neighbours (beyond both half widths), m.
CORRIDOR_SEPARATION = 0.6
#: Margin of the bounds around everything on the course, m.
BOUNDS_MARGIN = 1.5
#: Obstacle kinds the generator places.
OBSTACLE_KINDS = ("step", "hump", "stair")
#: Redraws before giving up on a seed (never reached in the tests' 1,000 seeds per level).
MAX_ATTEMPTS = 200


@dataclass(frozen=True)
class Difficulty:
    """One level's ranges, each ``(low, high)`` sampled uniformly (integers inclusive)."""

    segments: tuple[int, int]  # straight segments of the route
    segment_length: tuple[float, float]  # m, a segment without obstacles
    turn_deg: tuple[float, float]  # |turn| between segments, degrees (the side is random)
    corridor_width: tuple[float, float]  # m, between the cone walls' centres, per segment
    obstacles: tuple[int, int]  # number of obstacles on the course
    step_height: tuple[float, float]  # m, a single step
    step_depth: tuple[float, float]  # m, along the route
    stair_lower: tuple[float, float]  # m, the lower tier's height
    stair_rise: tuple[float, float]  # m, the upper tier over the lower one
    stair_depth: tuple[float, float]  # m, the lower tier's depth (the upper one is 0.4 m shorter, centred)
    ramp_deg: tuple[float, float]  # degrees, each ramp of a hump
    ramp_run: tuple[float, float]  # m, each ramp's length along the route


#: The levels, easiest first. ``hard`` reaches the climbing and slope limits, never past them.
DIFFICULTIES: dict[str, Difficulty] = {
    "easy": Difficulty(
        segments=(3, 4),
        segment_length=(2.0, 3.5),
        turn_deg=(20.0, 60.0),
        corridor_width=(1.2, 1.8),
        obstacles=(1, 2),
        step_height=(0.03, 0.054),
        step_depth=(1.0, 1.4),
        stair_lower=(0.03, 0.054),
        stair_rise=(0.02, 0.04),
        stair_depth=(1.2, 1.4),
        ramp_deg=(4.0, 8.0),
        ramp_run=(0.5, 0.6),
    ),
    "medium": Difficulty(
        segments=(4, 6),
        segment_length=(1.8, 3.5),
        turn_deg=(30.0, 90.0),
        corridor_width=(0.9, 1.5),
        obstacles=(2, 3),
        step_height=(0.04, 0.07),
        step_depth=(0.9, 1.4),
        stair_lower=(0.04, 0.06),
        stair_rise=(0.03, 0.05),
        stair_depth=(1.1, 1.4),
        ramp_deg=(6.0, 10.0),
        ramp_run=(0.45, 0.6),
    ),
    "hard": Difficulty(
        segments=(5, 7),
        segment_length=(1.6, 3.0),
        turn_deg=(45.0, 120.0),
        corridor_width=(0.78, 1.1),
        obstacles=(3, 4),
        step_height=(0.06, CLIMB_LIMIT),
        step_depth=(0.8, 1.4),
        stair_lower=(0.05, 0.08),
        stair_rise=(0.03, 0.06),
        stair_depth=(1.0, 1.4),
        ramp_deg=(8.0, SLOPE_LIMIT_DEG),
        ramp_run=(0.4, 0.6),
    ),
}

STAIR_UPPER_INSET = 0.2  # the upper tier starts and ends this far inside the lower one (course: 0.2 m), m


class CourseGenerationError(RuntimeError):
    """No valid course within MAX_ATTEMPTS draws (a generator bug: the tests check 1,000 seeds per level)."""


@dataclass(frozen=True)
class _Obstacle:
    kind: str
    length: float  # m along the route
    heights: tuple[float, ...]  # step: (h,); stair: (lower, total); hump: (peak,)
    ramp_run: float = 0.0


def _uniform(rng: np.random.Generator, bounds: tuple[float, float]) -> float:
    return float(rng.uniform(bounds[0], bounds[1]))


def _integer(rng: np.random.Generator, bounds: tuple[int, int]) -> int:
    return int(rng.integers(bounds[0], bounds[1] + 1))


def _draw_obstacle(rng: np.random.Generator, level: Difficulty) -> _Obstacle:
    kind = OBSTACLE_KINDS[int(rng.integers(len(OBSTACLE_KINDS)))]
    if kind == "step":
        return _Obstacle("step", _uniform(rng, level.step_depth), (_uniform(rng, level.step_height),))
    if kind == "stair":
        lower = _uniform(rng, level.stair_lower)
        return _Obstacle("stair", _uniform(rng, level.stair_depth), (lower, lower + _uniform(rng, level.stair_rise)))
    run = _uniform(rng, level.ramp_run)
    peak = run * math.tan(math.radians(_uniform(rng, level.ramp_deg)))
    return _Obstacle("hump", 2 * run, (peak,), ramp_run=run)


def _blocks(ob: _Obstacle, centre: np.ndarray, heading: float, width: float, tag: str) -> tuple[list[Box], list[Ramp]]:
    """The boxes and ramps of one obstacle centred at ``centre`` across a corridor of ``width``."""
    cx, cy = float(centre[0]), float(centre[1])
    yaw = heading - math.pi / 2  # local +y along the heading
    half_w = width / 2 + BLOCK_OVERHANG
    if ob.kind == "step":
        return [Box(f"{tag}_step", cx - half_w, cx + half_w, cy - ob.length / 2, cy + ob.length / 2, ob.heights[0], yaw)], []
    if ob.kind == "stair":
        lower, total = ob.heights
        upper = ob.length / 2 - STAIR_UPPER_INSET
        return [
            Box(f"{tag}_stair_lower", cx - half_w, cx + half_w, cy - ob.length / 2, cy + ob.length / 2, lower, yaw),
            Box(f"{tag}_stair_upper", cx - half_w, cx + half_w, cy - upper, cy + upper, total, yaw),
        ], []
    d = np.array([math.cos(heading), math.sin(heading)])
    run, peak = ob.ramp_run, ob.heights[0]
    ramps = []
    for name, offset, (h0, h1) in (("up", -run / 2, (0.0, peak)), ("down", run / 2, (peak, 0.0))):
        rx, ry = (float(v) for v in centre + offset * d)
        ramps.append(Ramp(f"{tag}_hump_{name}", rx - half_w, rx + half_w, ry - run / 2, ry + run / 2, h0, h1, yaw))
    return [], ramps


def _offset_walls(points: np.ndarray, half_widths: np.ndarray) -> list[np.ndarray]:
    """Left and right wall polylines of the route ``points`` (K+1, 2) with ``half_widths`` (K,) per
    segment: each segment's line offset sideways, consecutive lines meeting where they intersect."""
    d = np.diff(points, axis=0)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    normal = np.column_stack([-d[:, 1], d[:, 0]])  # left of the heading
    walls = []
    for side in (1.0, -1.0):
        starts = points[:-1] + side * half_widths[:, None] * normal
        verts = [starts[0]]
        for i in range(len(d) - 1):
            # intersect line i (starts[i] + t d[i]) with line i+1 (starts[i+1] + u d[i+1])
            a = np.column_stack([d[i], -d[i + 1]])
            t, _ = np.linalg.solve(a, starts[i + 1] - starts[i])
            verts.append(starts[i] + t * d[i])
        verts.append(points[-1] + side * half_widths[-1] * normal[-1])
        walls.append(np.array(verts))
    return walls


def _cones_along(wall: np.ndarray) -> np.ndarray:
    """Cone centres every CONE_SPACING along each piece of ``wall``, a cone at every vertex."""
    out = [wall[:1]]
    for a, b in zip(wall[:-1], wall[1:]):
        length = float(np.linalg.norm(b - a))
        n = max(1, round(length / CONE_SPACING))
        t = np.arange(1, n + 1)[:, None] / n
        out.append(a + t * (b - a))
    return np.vstack(out)


def _segment_distance(p0: np.ndarray, p1: np.ndarray, q0: np.ndarray, q1: np.ndarray) -> float:
    """Shortest distance between the segments p0-p1 and q0-q1 (they do not cross: checked apart)."""
    ends = route_clearance(np.array([q0, q1]), np.array([p0, p1]))
    others = route_clearance(np.array([p0, p1]), np.array([q0, q1]))
    return float(min(ends.min(), others.min()))


def _segments_cross(p0, p1, q0, q1) -> bool:
    def orient(a, b, c):
        return (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])

    return (orient(p0, p1, q0) * orient(p0, p1, q1) < 0) and (orient(q0, q1, p0) * orient(q0, q1, p1) < 0)


@dataclass(frozen=True)
class _Layout:
    points: np.ndarray  # (K+1, 2) route vertices: segment starts and the last end
    widths: np.ndarray  # (K,) corridor width per segment
    placements: tuple[tuple[int, float, _Obstacle], ...]  # (segment, distance of the obstacle's centre, obstacle)


def turn_margin(turn: float, width_before: float, width_after: float) -> float:
    """Straight length a turn takes from each segment it joins, m: the inner wall's corner reaches
    back by half the wider corridor x tan(|turn| / 2), and the dog needs half a corridor more to be straight."""
    wide = max(width_before, width_after) / 2
    return wide * math.tan(abs(turn) / 2) + wide


def _draw_layout(rng: np.random.Generator, level: Difficulty) -> _Layout:
    n_seg = _integer(rng, level.segments)
    widths = np.array([_uniform(rng, level.corridor_width) for _ in range(n_seg)])
    turns = [(1.0 if rng.uniform() < 0.5 else -1.0) * math.radians(_uniform(rng, level.turn_deg)) for _ in range(n_seg - 1)]
    obstacles = [_draw_obstacle(rng, level) for _ in range(_integer(rng, level.obstacles))]
    # obstacles go on segments 1..K-1 in route order (segment 0 is the start straight); several may share one
    holder = np.sort(rng.integers(1, n_seg, size=len(obstacles)))
    heading = float(rng.uniform(-math.pi, math.pi))
    points = [np.zeros(2)]
    placements = []
    for k in range(n_seg):
        mine = [ob for ob, h in zip(obstacles, holder) if h == k]
        before = turn_margin(turns[k - 1], widths[k - 1], widths[k]) if k > 0 else SPAWN_INTO_SEGMENT + DOG_LENGTH
        after = turn_margin(turns[k], widths[k], widths[k + 1]) if k < n_seg - 1 else FINISH_BEFORE_END + DOG_LENGTH
        if mine:
            needed = before + RUN_IN + sum(ob.length for ob in mine) + OBSTACLE_GAP * (len(mine) - 1) + RUN_OUT + after
        else:
            needed = before + after + DOG_LENGTH
        length = max(_uniform(rng, level.segment_length), needed)
        s = before + RUN_IN + (length - needed) / 2
        for ob in mine:
            placements.append((k, s + ob.length / 2, ob))
            s += ob.length + OBSTACLE_GAP
        points.append(points[-1] + length * np.array([math.cos(heading), math.sin(heading)]))
        if k < n_seg - 1:
            heading += turns[k]
    return _Layout(np.array(points), widths, tuple(placements))


def _build_track(layout: _Layout, name: str) -> Track:
    points, widths = layout.points, layout.widths
    d = np.diff(points, axis=0)
    lengths = np.linalg.norm(d, axis=1)
    d = d / lengths[:, None]
    headings = np.arctan2(d[:, 1], d[:, 0])
    boxes: list[Box] = []
    ramps: list[Ramp] = []
    for i, (k, s, ob) in enumerate(layout.placements):
        b, r = _blocks(ob, points[k] + s * d[k], float(headings[k]), float(widths[k]), f"ob{i}")
        boxes += b
        ramps += r
    walls = _offset_walls(points, widths / 2)
    cones_xy = np.vstack([_cones_along(w) for w in walls])
    spawn_xy = points[0] + SPAWN_INTO_SEGMENT * d[0]
    finish_mid = points[-1] - FINISH_BEFORE_END * d[-1]
    left = np.array([-d[-1, 1], d[-1, 0]])
    half = widths[-1] / 2
    finish = FinishLine(
        tuple((finish_mid - half * left).tolist()), tuple((finish_mid + half * left).tolist()), float(headings[-1])
    )
    centerline = np.vstack([spawn_xy, points[1:]])
    everything = np.vstack([cones_xy, centerline])
    lo, hi = everything.min(axis=0) - BOUNDS_MARGIN, everything.max(axis=0) + BOUNDS_MARGIN
    flat = Track(
        name=name,
        cones=np.zeros((0, 3)),
        boxes=tuple(boxes),
        ramps=tuple(ramps),
        spawn=Pose2D(0, 0, 0),
        finish=finish,
        bounds=Bounds(0, 1, 0, 1),
        centerline=centerline,
    )
    cones = np.column_stack([cones_xy, flat.ground_height(cones_xy[:, 0], cones_xy[:, 1])])
    return Track(
        name=name,
        cones=cones,
        boxes=tuple(boxes),
        ramps=tuple(ramps),
        spawn=Pose2D(float(spawn_xy[0]), float(spawn_xy[1]), float(headings[0])),
        finish=finish,
        bounds=Bounds(float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1])),
        centerline=centerline,
        cone_shape=ConeShape(),
        description=f"generated course ({name}): {len(lengths)} segments, {len(layout.placements)} obstacles "
        f"({', '.join(ob.kind for _, _, ob in layout.placements)})",
    )


def course_problems(track: Track, layout: _Layout | None = None) -> list[str]:
    """What makes a generated course invalid (empty: valid). Checks only the track itself when
    ``layout`` is None: the route clear of every cone by the dog's half width plus a cone's radius,
    corridors that are not neighbours apart, obstacles spanning the corridor away from the turns,
    start and finish clear of obstacles, every rise and ramp within the climbing limits."""
    problems = []
    basic = track.layout_problem()
    if basic:
        problems.append(basic)
    route = track.centerline
    radius = track.cone_shape.base_diameter / 2
    if len(track.cones):
        gap = route_clearance(route, track.cones[:, :2])
        if gap.min() < DOG_HALF_WIDTH + radius:
            problems.append(f"a cone stands {gap.min():.3f} m from the route (the dog needs {DOG_HALF_WIDTH + radius:.3f} m)")
    seg = list(zip(route[:-1], route[1:]))
    widths = layout.widths if layout is not None else None
    for i in range(len(seg)):
        for j in range(i + 2, len(seg)):
            if _segments_cross(*seg[i], *seg[j]):
                problems.append(f"route segments {i} and {j} cross")
                continue
            need = CORRIDOR_SEPARATION + ((widths[i] + widths[j]) / 2 if widths is not None else 2 * DOG_HALF_WIDTH)
            if _segment_distance(*seg[i], *seg[j]) < need:
                problems.append(f"corridors {i} and {j} pass within {need:.2f} m of each other")
    blocks = [*track.boxes, *track.ramps]
    for block in blocks:
        rise = block.height if isinstance(block, Box) else max(block.height_start, block.height_end)
        if isinstance(block, Ramp) and abs(math.degrees(block.angle)) > SLOPE_LIMIT_DEG + 1e-9:
            problems.append(f"{block.name} is steeper than {SLOPE_LIMIT_DEG} degrees")
        if isinstance(block, Box):
            under = [
                b.height
                for b in track.boxes
                if b is not block and b.height < block.height and _contains(b.corners(), block.center)
            ]
            base = max(under, default=0.0)
            if rise - base > CLIMB_LIMIT + 1e-9:
                problems.append(f"{block.name} rises {rise - base:.3f} m (limit {CLIMB_LIMIT} m)")
    for where, xy in (("spawn", np.array([track.spawn.x, track.spawn.y])), ("finish", track.finish_point)):
        for block in blocks:
            c = block.corners()
            if _contains(c, xy) or route_clearance(np.vstack([c, c[:1]]), xy[None])[0] < DOG_LENGTH + 0.5:
                problems.append(f"{block.name} is within {DOG_LENGTH + 0.5} m of the {where}")
    if layout is not None:
        problems += _span_problems(track, layout)
    return problems


def _contains(corners: np.ndarray, xy) -> bool:
    """Whether the convex quadrilateral ``corners`` (counter-clockwise or clockwise) holds ``xy``."""
    xy = np.asarray(xy, dtype=float)
    edges = np.roll(corners, -1, axis=0) - corners
    rel = xy - corners
    cross = edges[:, 0] * rel[:, 1] - edges[:, 1] * rel[:, 0]
    return bool(np.all(cross >= -1e-12) or np.all(cross <= 1e-12))


def _span_problems(track: Track, layout: _Layout) -> list[str]:
    """Each obstacle spans its corridor (both walls' cones beside it stand on it) and sits on a straight part."""
    problems = []
    points = layout.points
    d = np.diff(points, axis=0)
    lengths = np.linalg.norm(d, axis=1)
    d = d / lengths[:, None]
    radius = track.cone_shape.base_diameter / 2
    for i, (k, s, ob) in enumerate(layout.placements):
        left = np.array([-d[k, 1], d[k, 0]])
        reach = layout.widths[k] / 2 + radius
        for along in (s - ob.length / 2 + 0.02, s + ob.length / 2 - 0.02):
            centre = points[k] + along * d[k]
            for side in (-1.0, 1.0):
                if track.ground_height_at(*(centre + side * reach * left)) <= 0.0:
                    problems.append(f"obstacle {i} ({ob.kind}) does not span its corridor")
        headings = np.arctan2(d[:, 1], d[:, 0])
        w = layout.widths
        before = turn_margin(headings[k] - headings[k - 1], w[k - 1], w[k]) if k > 0 else 0.0
        after = turn_margin(headings[k + 1] - headings[k], w[k], w[k + 1]) if k + 1 < len(lengths) else FINISH_BEFORE_END
        if s - ob.length / 2 < before or s + ob.length / 2 > lengths[k] - after:
            problems.append(f"obstacle {i} ({ob.kind}) reaches into a turn or the finish")
    return problems


def generate_course(seed: int, difficulty: str) -> Track:
    """The course of generator seed ``seed`` at ``difficulty`` (a key of :data:`DIFFICULTIES`)."""
    if difficulty not in DIFFICULTIES:
        raise ValueError(f"unknown difficulty {difficulty!r}; difficulties: {', '.join(DIFFICULTIES)}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"generator seed must be an integer >= 0, got {seed!r}")
    level = DIFFICULTIES[difficulty]
    rng = np.random.default_rng([int(seed), list(DIFFICULTIES).index(difficulty)])
    name = f"{difficulty}-{int(seed)}"
    for _ in range(MAX_ATTEMPTS):
        layout = _draw_layout(rng, level)
        track = _build_track(layout, name)
        if not course_problems(track, layout):
            return track
    raise CourseGenerationError(f"no valid {difficulty} course for seed {seed} in {MAX_ATTEMPTS} draws")


def difficulty_table() -> str:
    """The levels' ranges as a markdown table (rows: parameters, columns: levels)."""
    names = list(DIFFICULTIES)
    units = {"turn_deg": "deg", "ramp_deg": "deg", "segments": "", "obstacles": ""}
    rows = ["| parameter | " + " | ".join(names) + " |", "|---" * (len(names) + 1) + "|"]
    for f in fields(Difficulty):
        unit = units.get(f.name, "m")
        cells = []
        for n in names:
            lo, hi = getattr(DIFFICULTIES[n], f.name)
            cells.append(f"{lo}-{hi}" if isinstance(lo, int) else f"{lo:g}-{hi:g}")
        label = f.name.replace("_deg", "").replace("_", " ") + (f" ({unit})" if unit else "")
        rows.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(rows)
