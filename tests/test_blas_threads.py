"""Importing the package sets numpy's OpenBLAS to one thread (unless the user chose), and the
results it computes are those of a multi-threaded OpenBLAS, bit for bit."""

import json
import os
import subprocess
import sys

import mujoco
import numpy as np
from threadpoolctl import threadpool_limits

from awesomedog_gym.course_gen import generate_course
from awesomedog_gym.experts.pointcloud import camera_to_world, depth_to_points
from awesomedog_gym.sensors import DepthCamera
from awesomedog_gym.world import build_world
from tests.test_raycast import _place, _poses

_REPORT = (
    "import numpy, os, json\n"
    "import awesomedog_gym\n"
    "from threadpoolctl import threadpool_info\n"
    "libs = [i for i in threadpool_info() if i['internal_api'] == 'openblas' and 'numpy' in i['filepath']]\n"
    "print(json.dumps([[i['num_threads'] for i in libs], os.environ.get('OPENBLAS_NUM_THREADS')]))\n"
)


def _openblas_after_import(env_value: str | None) -> list:
    env = {k: v for k, v in os.environ.items() if k != "OPENBLAS_NUM_THREADS"}
    if env_value is not None:
        env["OPENBLAS_NUM_THREADS"] = env_value
    out = subprocess.run([sys.executable, "-c", _REPORT], env=env, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_import_sets_numpy_openblas_to_one_thread_and_the_variable_for_later_libraries():
    threads, variable = _openblas_after_import(None)
    assert threads == [1]  # numpy was imported first: limited where it is loaded
    assert variable == "1"  # scipy's copy, loaded later, reads it


def test_a_users_openblas_setting_wins():
    threads, variable = _openblas_after_import("2")
    assert threads == [2] and variable == "2"


def test_depth_and_point_clouds_are_the_same_with_one_or_two_blas_threads():
    track = generate_course(3, "medium")
    model, _ = build_world(track)
    data = mujoco.MjData(model)
    cam = DepthCamera(model, width=320, height=240)
    for x, y, yaw in _poses(track, 3):
        _place(model, data, track, x, y, yaw, pitch=0.1)
        results = []
        for n in (1, 2):
            with threadpool_limits(limits=n, user_api="blas"):
                depth = cam.render(data)
                pts = camera_to_world(depth_to_points(depth, cam.intrinsics), data.cam_xpos[cam.camera_id], np.eye(3))
            results.append((depth, pts))
        assert np.count_nonzero(results[0][0]) > 0.3 * depth.size
        np.testing.assert_array_equal(results[0][0], results[1][0])
        np.testing.assert_array_equal(results[0][1], results[1][1])
