"""The tiled, threaded depth cast gives the very image of one plain ``mj_multiRay`` call."""

import math

import mujoco
import numpy as np
import pytest

from awesomedog_gym.course_gen import generate_course
from awesomedog_gym.raycast import Tiles
from awesomedog_gym.robot import DEFAULT_POSE, NOMINAL_HEIGHT
from awesomedog_gym.sensors import DepthCamera
from awesomedog_gym.world import build_world


def _poses(track, n):
    """``n`` (x, y, yaw) along the centre line, facing along it (yaw jittered so views vary)."""
    cl = track.centerline
    seg = np.diff(cl, axis=0)
    cum = np.concatenate([[0.0], np.cumsum(np.linalg.norm(seg, axis=1))])
    out = []
    for k, s in enumerate(np.linspace(0.2, cum[-1] - 0.5, n)):
        i = min(int(np.searchsorted(cum, s, side="right")) - 1, len(seg) - 1)
        xy = cl[i] + (s - cum[i]) / (cum[i + 1] - cum[i]) * seg[i]
        out.append((float(xy[0]), float(xy[1]), math.atan2(seg[i, 1], seg[i, 0]) + 0.3 * math.sin(k)))
    return out


def _place(model, data, track, x, y, yaw, pitch=0.0):
    data.qpos[:3] = (x, y, NOMINAL_HEIGHT + float(track.ground_height(x, y)))
    q_yaw = np.array([math.cos(yaw / 2), 0, 0, math.sin(yaw / 2)])
    q_pitch = np.array([math.cos(pitch / 2), 0, math.sin(pitch / 2), 0])
    mujoco.mju_mulQuat(data.qpos[3:7], q_yaw, q_pitch)
    data.qpos[7:15] = DEFAULT_POSE
    mujoco.mj_forward(model, data)


def _reference(cam, data):
    """Depth from one plain mj_multiRay on the simulation model (the path before the caster)."""
    return DepthCamera(cam.model, width=cam.intrinsics.width, height=cam.intrinsics.height, tile=None).render(data)


@pytest.mark.parametrize("name", ["course", "generated-medium-3", "generated-hard-11"])
def test_tiled_threaded_depth_is_the_plain_cast_bit_for_bit(course, name):
    track = course if name == "course" else generate_course(int(name.rsplit("-", 1)[1]), name.split("-")[1])
    model, _ = build_world(track)
    data = mujoco.MjData(model)
    size = (320, 240) if name == "course" else (160, 120)
    plain = DepthCamera(model, width=size[0], height=size[1], tile=None)
    casters = [DepthCamera(model, width=size[0], height=size[1], threads=t, tile=tile) for t, tile in [(1, 40), (3, 17)]]
    hits = 0
    for k, (x, y, yaw) in enumerate(_poses(track, 5)):
        _place(model, data, track, x, y, yaw, pitch=0.15 * (k % 3 - 1))
        ref = plain.render(data)
        hits += int(np.count_nonzero(ref))
        for cam in casters:
            np.testing.assert_array_equal(cam.render(data), ref)
    assert hits > 0.3 * 5 * size[0] * size[1]  # the views do see the course


def test_cast_is_exact_with_free_cones_knocked_about(course):
    """Dynamic cones move: the caster reads their poses every cast."""
    model, ids = build_world(course, dynamic_cones=True)
    data = mujoco.MjData(model)
    x, y, yaw = _poses(course, 4)[1]
    _place(model, data, course, x, y, yaw)
    cam = DepthCamera(model, width=160, height=120, threads=2)
    before = cam.render(data)
    # Tip the cones ahead of the dog over and shift them by 0.1 m.
    for body in ids.cone_bodies:
        jnt = model.body_jntadr[body]
        adr = model.jnt_qposadr[jnt]
        data.qpos[adr : adr + 3] += (0.1, 0.05, 0.02)
        data.qpos[adr + 3 : adr + 7] = (math.cos(0.6), math.sin(0.6), 0.0, 0.0)
    mujoco.mj_forward(model, data)
    after = cam.render(data)
    assert np.count_nonzero(after != before) > 50  # the cones did move in the image
    np.testing.assert_array_equal(after, _reference(cam, data))


def test_batched_render_gives_each_envs_own_image(course):
    model, _ = build_world(course)
    datas = [mujoco.MjData(model) for _ in range(3)]
    for data, (x, y, yaw) in zip(datas, _poses(course, 3)):
        _place(model, data, course, x, y, yaw)
    cam = DepthCamera(model, width=80, height=60, threads=2)
    batch = cam.render_batch(datas)
    assert batch.shape == (3, 60, 80) and batch.dtype == np.float32
    for image, data in zip(batch, datas):
        np.testing.assert_array_equal(image, _reference(cam, data))
    assert not np.array_equal(batch[0], batch[1])


def test_rebinding_to_another_course_casts_in_that_course(course):
    model_a, _ = build_world(course)
    track_b = generate_course(5, "easy")
    model_b, _ = build_world(track_b)
    cam = DepthCamera(model_a, width=80, height=60, threads=2)
    cam.bind(model_b)
    data = mujoco.MjData(model_b)
    x, y, yaw = _poses(track_b, 3)[1]
    _place(model_b, data, track_b, x, y, yaw)
    np.testing.assert_array_equal(cam.render(data), _reference(cam, data))


def test_tiles_cover_every_ray_once_and_bound_them():
    rays = np.random.default_rng(0).normal(size=(12, 3))
    with pytest.raises(ValueError, match="not a pinhole grid"):
        Tiles.of(rays / np.linalg.norm(rays, axis=1, keepdims=True), 4, 3, 2)
    from awesomedog_gym.sensors import CameraIntrinsics

    r = CameraIntrinsics.from_fovy(37, 23, 90.0).pixel_rays()
    r /= np.linalg.norm(r, axis=1, keepdims=True)
    tiles = Tiles.of(r, 37, 23, 8)
    assert np.array_equal(np.sort(tiles.order), np.arange(37 * 23))
    for t in range(len(tiles.planes)):
        inside = r[tiles.order[tiles.bounds[t] : tiles.bounds[t + 1]]] @ tiles.planes[t].T
        assert inside.min() >= -1e-12


def test_a_pickled_or_copied_camera_casts_the_same_image(course):
    """Envs get copied and pickled (vector envs): the caster's slot models are rebuilt, not pickled."""
    import copy
    import pickle

    model, _ = build_world(course)
    data = mujoco.MjData(model)
    x, y, yaw = _poses(course, 3)[1]
    _place(model, data, course, x, y, yaw)
    cam = DepthCamera(model, width=80, height=60, threads=2)
    image = cam.render(data)
    for other in (pickle.loads(pickle.dumps(cam)), copy.deepcopy(cam)):
        np.testing.assert_array_equal(other.render(data), image)
