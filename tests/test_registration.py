"""The pose correction's algorithms on synthetic clouds: the floor's height, cone fits, the planar
alignment, and the whole registration recovering a known odometry offset."""

import math

import numpy as np
import pytest

from awesomedog_gym.experts.cone_landmarks import ConeMap, fit_cone, fit_cones, fit_cones_batch
from awesomedog_gym.experts.expert_config import ExpertConfig
from awesomedog_gym.experts.registration import Registration, RegistrationConfig
from awesomedog_gym.experts.se2 import align_se2, apply_se2
from awesomedog_gym.experts.surfaces import fit_floor_height, image_normals
from awesomedog_gym.track import ConeShape
from awesomedog_gym.world import CONE_SIDES

SHAPE = ConeShape()
RES = 0.05  # the map's cell, m
TOL = 0.01  # the ground filter's tolerance, m


def cone_side(centre, base_z, viewer, rng, n=60):
    """Points on the half of a world-built cone (a CONE_SIDES-gon with a vertex along +x) facing
    ``viewer``, sampled on its facets (not from the module's radius formula), and their normals."""
    rb, rt, h = SHAPE.base_diameter / 2, SHAPE.top_diameter / 2, SHAPE.height
    toward = math.atan2(viewer[1] - centre[1], viewer[0] - centre[0])
    bearing = toward + rng.uniform(-math.pi / 2, math.pi / 2, n)
    k = np.floor(np.mod(bearing, 2 * math.pi) / (2 * math.pi / CONE_SIDES))
    a0, a1 = k * 2 * math.pi / CONE_SIDES, (k + 1) * 2 * math.pi / CONE_SIDES
    # The point of the facet between vertices k and k+1 in the direction ``bearing``.
    v0, v1 = np.column_stack([np.cos(a0), np.sin(a0)]), np.column_stack([np.cos(a1), np.sin(a1)])
    d = np.column_stack([np.cos(bearing), np.sin(bearing)])
    edge = v1 - v0
    t = (v0[:, 0] * d[:, 1] - v0[:, 1] * d[:, 0]) / (d[:, 0] * edge[:, 1] - d[:, 1] * edge[:, 0])
    unit = v0 + t[:, None] * edge  # on the unit polygon
    z = rng.uniform(0.01, h - 0.01, n)
    radius = rb - (rb - rt) * z / h
    xy = np.asarray(centre) + unit * radius[:, None]
    mid = (a0 + a1) / 2
    normals = np.column_stack([np.cos(mid), np.sin(mid), np.full(n, (rb - rt) / h)])
    normals /= np.linalg.norm(normals, axis=1)[:, None]
    return np.column_stack([xy, base_z + z]), normals


def floor_patch(centre, height, size, rng, n=600):
    xy = np.asarray(centre) + rng.uniform(-size / 2, size / 2, (n, 2))
    return np.column_stack([xy, np.full(n, height)]), np.tile([0.0, 0.0, 1.0], (n, 1))


def corridor_frame(rng, viewer=(0.0, 0.0), offset=(0.0, 0.0, 0.0)):
    """A frame seen from ``viewer``: the floor and two rows of cones 0.375 m apart along +y, 0.4 m
    either side, moved by the planar motion ``offset`` (dx, dy, dyaw about the viewer)."""
    pts, nrm = [floor_patch((0.0, 1.0), 0.0, 2.0, rng)[0]], [floor_patch((0.0, 1.0), 0.0, 2.0, rng)[1]]
    for x in (-0.4, 0.4):
        for y in np.arange(0.3, 2.2, 0.375):
            p, n = cone_side((x, y), 0.0, viewer, rng)
            pts.append(p)
            nrm.append(n)
    points, normals = np.concatenate(pts), np.concatenate(nrm)
    dx, dy, dyaw = offset
    moved = apply_se2(points, np.asarray(viewer, dtype=float), dx, dy, dyaw)
    normals = normals.copy()
    c, s = math.cos(dyaw), math.sin(dyaw)
    normals[:, :2] = normals[:, :2] @ np.array([[c, s], [-s, c]])
    return moved, normals


# ---------------------------------------------------------------------------- floor
def test_floor_height_is_the_lowest_large_plane_not_a_step_top_nor_a_ramp():
    rng = np.random.default_rng(0)
    floor, _ = floor_patch((1.0, 0.0), 0.012, 0.8, rng, n=300)
    step, _ = floor_patch((1.0, 1.0), 0.062, 1.0, rng, n=2000)  # a bigger, higher plane: a step's top
    found = fit_floor_height(np.concatenate([floor, step]), np.zeros(2), 0.0, 0.1, 2.0, 0.01, 100)
    assert found == pytest.approx(0.012, abs=1e-9)
    # A 6 degree ramp alone spreads over many bins: no plane.
    xy = rng.uniform(0.5, 1.5, (3000, 2))
    ramp = np.column_stack([xy, (xy[:, 0] - 0.5) * math.tan(math.radians(6.0))])
    assert fit_floor_height(ramp, np.zeros(2), 0.0, 0.1, 2.0, 0.01, 100) is None
    # Outside the near field or the window nothing counts.
    assert fit_floor_height(floor, np.array([10.0, 0.0]), 0.0, 0.1, 2.0, 0.01, 100) is None
    assert fit_floor_height(floor, np.zeros(2), 0.1, 0.05, 2.0, 0.01, 100) is None


def test_image_normals_of_a_plane_are_its_normal_and_nan_across_a_depth_edge():
    focal, h, w = 45.0, 12, 16
    u, v = np.meshgrid(np.arange(w) - w / 2, np.arange(h) - h / 2)
    depth = np.full((h, w), 2.0)
    depth[:, 10:] = 4.0  # a wall twice as far on the right
    grid = np.stack([u * depth / focal, v * depth / focal, depth], axis=-1)
    n = image_normals(grid, depth, focal)
    assert np.allclose(np.abs(n[3:-3, 2:8, 2]), 1.0)
    assert np.all(np.isnan(n[:, 9:11, 0]))  # the columns next to the jump
    assert np.all(np.isnan(n[0])) and np.all(np.isnan(n[:, -1]))


# ---------------------------------------------------------------------------- cones
@pytest.mark.parametrize("base_z", [0.0, 0.057])
def test_a_cone_seen_from_one_side_is_centred_to_a_millimetre(base_z):
    rng = np.random.default_rng(1)
    centre, viewer = np.array([0.73, 1.41]), np.array([0.0, 0.0])
    points, _ = cone_side(centre, base_z, viewer, rng, n=40)
    found, rms, variance = fit_cone(points, base_z, viewer, SHAPE)
    assert np.linalg.norm(found - centre) < 1e-3 and rms < 1e-3 and variance > 0
    # The base unknown (fitted too): coarser, and the fit says so.
    free, _, free_variance = fit_cone(points, None, viewer, SHAPE)
    assert np.linalg.norm(free - centre) < 5e-3 and free_variance > variance


def test_cones_fitted_together_are_each_fitted_as_alone():
    """The batched fit keeps each cone's sums to its own points: three cones (one on a fitted
    base, one of a few points that needs more iterations) come out as fitted one at a time."""
    rng = np.random.default_rng(4)
    viewer = np.array([0.2, -0.3])
    parts = [cone_side((0.5, 1.0), 0.0, viewer, rng, n=50)[0], cone_side((-0.6, 1.5), 0.04, viewer, rng, n=30)[0]]
    parts.append(cone_side((1.2, 0.9), 0.0, viewer, rng, n=9)[0])
    bases = [0.0, None, 0.0]
    starts = np.cumsum([0] + [len(p) for p in parts[:-1]])
    centres, rms, variance = fit_cones_batch(
        np.concatenate(parts), starts, np.array([np.nan if b is None else b for b in bases]), viewer, SHAPE
    )
    for part, base, centre, err, var in zip(parts, bases, centres, rms, variance):
        alone = fit_cone(part, base, viewer, SHAPE)
        assert np.allclose(centre, alone[0], atol=1e-12) and err == pytest.approx(alone[1], abs=1e-12)
        assert var == pytest.approx(alone[2], rel=1e-9) and 0 < var < 1e-4


def test_fit_cones_finds_the_cones_and_not_a_wall():
    rng = np.random.default_rng(2)
    viewer = np.zeros(2)
    truth = np.array([[0.4, 1.0], [-0.4, 1.2], [0.5, 1.8]])
    parts = [cone_side(c, 0.0, viewer, rng)[0] for c in truth]
    wall = np.column_stack([np.full(300, 1.5), rng.uniform(0.0, 1.5, 300), rng.uniform(0.0, 0.3, 300)])
    fit = fit_cones(np.concatenate([*parts, wall]), viewer, SHAPE, 0.025, 9, 0.005)
    assert len(fit.centres) == 3
    d = np.linalg.norm(fit.centres[:, None] - truth[None], axis=2).min(axis=1)
    assert np.all(d < 1e-3)


def test_align_se2_recovers_a_known_motion_about_the_centre():
    rng = np.random.default_rng(3)
    src = rng.uniform(-2, 2, (6, 2))
    centre = np.array([0.5, -0.3])
    dst = apply_se2(np.column_stack([src, np.zeros(6)]), centre, 0.04, -0.03, math.radians(1.5))[:, :2]
    est = align_se2(src, dst, np.ones(6), centre)
    assert (est.dx, est.dy, est.dyaw) == pytest.approx((0.04, -0.03, math.radians(1.5)), abs=1e-9)
    one = align_se2(src[:1], dst[:1], np.ones(1), centre)  # one pair: a translation only
    assert one.dyaw == 0.0 and np.allclose(src[0] + (one.dx, one.dy), dst[0])


def test_cone_map_matches_within_the_distance_and_leaves_ambiguous_cones_out():
    cones = ConeMap()
    cones.update(np.array([[0.0, 0.0], [1.0, 0.0]]), np.ones(2), np.array([-1, -1]), 0.2)
    matched = cones.match(np.array([[0.02, 0.0], [0.5, 0.0], [0.85, 0.0]]), 0.1)
    assert matched.tolist() == [0, -1, -1]
    cones.update(np.array([[0.02, 0.0], [0.5, 0.0], [0.85, 0.0]]), np.ones(3), matched, 0.2)
    assert len(cones) == 3  # the cone at 0.5 m is new; the one 0.15 m from a mapped cone is left out
    assert cones.centres[0] == pytest.approx([0.01, 0.0])


# ------------------------------------------------------------------ the registration
def _registration(**overrides) -> Registration:
    return Registration(RegistrationConfig(**overrides), RES, TOL, SHAPE)


def test_registration_recovers_a_known_odometry_offset():
    """The second frame seen from a pose the odometry has 6.7 cm and 1.5 degrees wrong: the internal
    correction undoes it within 2 mm and 0.05 degrees, and the published one follows (past the dead band)."""
    rng = np.random.default_rng(4)
    reg = _registration()
    points, normals = corridor_frame(rng)
    reg.register(points, normals, np.zeros(3))
    assert len(reg.cones) >= 8 and reg.correction.is_zero
    # The odometry says the trunk is 0.04 m east, 0.02 m north and 1 degree left of where it is:
    # its cloud is the true one moved by that (about the trunk the odometry gives).
    drift = (0.06, 0.03, math.radians(1.5))
    odom = np.array([drift[0], drift[1], 0.0])
    points, normals = corridor_frame(rng, offset=drift)
    reg._since_xy = 1.5  # 1.5 m walked: the gate allows the drift of 1.5 m
    reg.register(points, normals, odom)
    i = reg.internal
    assert (i.dx, i.dy) == pytest.approx((-drift[0], -drift[1]), abs=2e-3)
    assert i.dyaw == pytest.approx(-drift[2], abs=math.radians(0.05))
    assert reg.correction == i


def test_a_correction_inside_the_dead_band_is_not_published_and_a_jump_is_refused():
    rng = np.random.default_rng(5)
    reg = _registration()
    reg.register(*corridor_frame(rng), np.zeros(3))
    reg._since_xy = 0.2
    reg.register(*corridor_frame(rng, offset=(0.01, 0.0, 0.0)), np.array([0.01, 0.0, 0.0]))
    assert reg.internal.dx == pytest.approx(-0.01, abs=2e-3)
    assert reg.correction.is_zero  # 1 cm < a 5 cm cell
    # 0.08 m more in one 0.2 m frame is far more than 0.05 m/m of drift: refused, the pose kept.
    reg._since_xy = 0.2
    before = reg.internal
    reg.register(*corridor_frame(rng, offset=(0.09, 0.0, 0.0)), np.array([0.09, 0.0, 0.0]))
    assert reg.rejected == 1 and reg.internal == before


def test_the_floor_fit_corrects_z_drift_and_exact_odometry_changes_nothing():
    rng = np.random.default_rng(6)
    reg = _registration()
    points, normals = corridor_frame(rng)
    reg.register(points, normals, np.zeros(3))
    assert reg.correction.is_zero
    shifted = points + np.array([0.0, 0.0, -0.012])  # the odometry's z 1.2 cm low
    reg._since_floor = 0.2
    reg.register(shifted, normals, np.zeros(3))
    assert reg.correction.dz == pytest.approx(0.012, abs=1e-9)
    assert reg.correction.dx == 0.0 and reg.correction.dyaw == 0.0


def test_corrected_pose_is_the_input_itself_while_the_correction_is_zero():
    reg = _registration()
    pose = (1.2345678, -2.5, 0.28, 3.1)
    assert reg.corrected_pose(*pose) == pose
    position, rotation = np.array([1.0, 2.0, 0.3]), np.eye(3)
    p, r = reg.corrected_body(position, rotation)
    assert p is position and r is rotation


# --------------------------------------------------------------------------- config
def test_registration_config_round_trips_and_refuses_unknown_keys_naming_the_stage():
    config = ExpertConfig.from_dict({"perception": {"registration": {"method": "none", "max_drift_rate": 0.08}}})
    assert config.perception.registration.method == "none"
    assert ExpertConfig.from_json(config.to_json()) == config
    with pytest.raises(ValueError, match=r"ExpertConfig\.perception\.registration.*bogus"):
        ExpertConfig.from_dict({"perception": {"registration": {"bogus": 1}}})
    with pytest.raises(ValueError, match="method must be one of"):
        ExpertConfig.from_dict({"perception": {"registration": {"method": "icp2"}}})
    with pytest.raises(ValueError, match="max_drift_rate must be a finite number >= 0"):
        RegistrationConfig(max_drift_rate=-1.0)


@pytest.mark.parametrize("base_z", [0.0, None])
@pytest.mark.parametrize("copies", [1, 5])
def test_a_blob_that_fixes_no_centre_is_rejected_without_warnings(base_z, copies):
    """Points that fix no centre (one point repeated; one vertical line, a pole's edge) leave the
    information rank-deficient, and rounding can give it any sign: the fit is refused (rms and
    variance inf, never a negative variance, which would weigh as a certain cone) and no overflow
    warning reaches the user."""
    import warnings

    line = np.column_stack([np.full(20, 0.5), np.full(20, 1.2), np.linspace(0.01, 0.3, 20)])
    points = np.repeat(line[:1], copies, axis=0) if copies > 1 else line
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        _, rms, variance = fit_cone(points, base_z, np.zeros(2), SHAPE)
    assert not math.isfinite(variance) or variance > 0
    if copies > 1:
        assert not math.isfinite(rms) and not math.isfinite(variance)
