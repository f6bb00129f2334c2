"""Rerun lap recordings (experts/rerun_log.py, ``awesomedog evaluate --rerun``), read back with Rerun's own reader."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import urllib.request
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import awesomedog_gym  # noqa: F401
from awesomedog_gym.cli import main
from awesomedog_gym.experts.expert_policy import ExpertConfig, ExpertPolicy
from awesomedog_gym.experts.rerun_log import RERUN_INSTALL_HINT
from awesomedog_gym.metrics import run_episode

try:
    import rerun  # noqa: F401

    HAVE_RERUN = True
except ImportError:  # the viz extra is not installed (make setup installs it)
    HAVE_RERUN = False

needs_rerun = pytest.mark.skipif(not HAVE_RERUN, reason="rerun-sdk (the viz extra) not installed")

STEPS = 150
# Rates unlike each other and the defaults, so that a cloud logged at the planning rate (or the reverse) is noticed.
CONFIG = ExpertConfig().with_overrides({"perception": {"map_every": 5}, "planning": {"planner": {"plan_every": 15}}})
MAP_EVERY, PLAN_EVERY = CONFIG.perception.map_every, CONFIG.planning.planner.plan_every

ENTITIES = {
    "/world/track/cones",
    "/world/track/blocks",
    "/world/track/finish",
    "/world/track/route",
    "/world/track/cones_hit",
    "/world/dog",
    "/world/follow",
    "/world/dog/body",
    "/world/dog/camera",
    "/world/feet",
    "/world/trajectory",
    "/world/pose_estimate",
    "/world/cloud",
    "/camera/depth",
    "/world/voxels",
    "/world/plan",
    "/world/goal",
    "/world/target",
    "/world/detection",
    "/world/maps/map1",
    "/world/maps/map1/image",
    "/world/maps/map2",
    "/world/maps/map2/image",
    "/world/maps/costmap",
    "/world/maps/costmap/image",
    "/expert/state",
    "/expert/mode",
    "/expert/state_id",
    "/expert/mode_id",
    "/expert/obstacle_ahead",
    "/expert/no_path",
    "/expert/log",
    "/command",
    "/lap/cones_hit",
    "/lap/progress",
}


def lap(recording_path: Path | None) -> tuple[object, ExpertPolicy, object]:
    """A TimeLimit lap of STEPS control steps on the course, seed 0, recorded to ``recording_path`` (None: not)."""
    env = gym.make("AwesomeDog/Parkour-v0", track="course", max_episode_steps=STEPS, **ExpertPolicy.env_kwargs(CONFIG))
    expert = ExpertPolicy.for_env(env, config=CONFIG)
    if recording_path is None:
        return env, expert, run_episode(env, expert, seed=0)
    from awesomedog_gym.experts.rerun_log import LapRecording

    recording = LapRecording(recording_path)
    result = run_episode(env, expert, seed=0, on_step=recording.observe(env, expert))
    assert recording.close() == recording_path
    return env, expert, result


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    path = tmp_path_factory.mktemp("rerun") / "lap.rrd"
    env, expert, result = lap(path)
    return path, env, expert, result


@needs_rerun
def test_the_recording_holds_what_the_expert_saw_and_decided(recorded):
    from rerun.chunk import RrdReader

    path, env, expert, result = recorded
    assert not path.with_name(path.name + ".tmp").exists()  # written under a temporary name, renamed when complete
    paths = set(RrdReader(str(path)).store().schema().entity_paths())
    missing = ENTITIES - paths
    assert not missing, f"not in the recording: {sorted(missing)}"
    assert len(env.unwrapped.track.ramps) == 2 and {"/world/track/ramps/0", "/world/track/ramps/1"} <= paths


@needs_rerun
def test_the_timeline_spans_the_lap(recorded):
    from awesomedog_gym.experts.rerun_log import recording_times

    path, env, expert, result = recorded
    assert result.steps == STEPS
    dt = env.unwrapped.dt
    times = recording_times(path)
    every = np.concatenate([t for t in times.values() if len(t)])
    assert every.min() == 0.0
    assert every.max() == pytest.approx(STEPS * dt)  # the env side after the last step
    assert every.max() == pytest.approx(result.sim_time)
    # The expert decides at the observation times 0, dt, ..., (STEPS - 1) dt; the dog is logged after each step.
    np.testing.assert_allclose(times["/command"], np.arange(STEPS) * dt, atol=1e-9)
    np.testing.assert_allclose(times["/world/dog"], np.arange(1, STEPS + 1) * dt, atol=1e-9)


@needs_rerun
def test_clouds_follow_the_mapping_rate_and_plans_the_replanning_rate(recorded):
    from awesomedog_gym.experts.rerun_log import recording_times

    path, env, expert, result = recorded
    dt = env.unwrapped.dt
    times = recording_times(path)
    assert (MAP_EVERY, PLAN_EVERY) == (5, 15)
    mapped = np.arange(0, STEPS, MAP_EVERY) * dt
    planned = np.arange(0, STEPS, PLAN_EVERY) * dt
    assert len(mapped) == expert.mapper.frames_inserted == 30
    assert len(planned) == 10
    for entity in ("/world/cloud", "/camera/depth"):
        np.testing.assert_allclose(times[entity], mapped, atol=1e-9, err_msg=entity)
    for entity in (
        "/world/plan",
        "/world/goal",
        "/world/voxels",
        "/world/maps/map1/image",
        "/world/maps/map2/image",
        "/expert/no_path",
    ):
        np.testing.assert_allclose(times[entity], planned, atol=1e-9, err_msg=entity)


@needs_rerun
def test_the_logged_values_are_the_experts_and_the_tracks(recorded):
    from awesomedog_gym.experts.rerun_log import PATH_Z, recording_column

    path, env, expert, result = recorded
    u = env.unwrapped
    t_last, plan = recording_column(path, "/world/plan", "LineStrips3D:strips")[-1]
    np.testing.assert_allclose(np.asarray(plan[0])[:, :2], expert.plan.path, atol=1e-5)
    assert np.allclose(np.asarray(plan[0])[:, 2], PATH_Z)
    _, cloud = recording_column(path, "/world/cloud", "Points3D:positions")[-1]
    np.testing.assert_allclose(np.asarray(cloud), expert.last_points, atol=1e-5)
    _, command = recording_column(path, "/command", "Scalars:scalars")[-1]
    np.testing.assert_allclose(command, expert.telemetry.commands[-1])
    ((t, cones),) = recording_column(path, "/world/track/cones", "Cylinders3D:centers")
    assert t is None and len(cones) == len(u.track.cones)  # static: holds at every time
    np.testing.assert_allclose(np.asarray(cones)[:, :2], u.track.cones[:, :2], atol=1e-5)
    _, trail = recording_column(path, "/world/trajectory", "LineStrips3D:strips")[-1]
    np.testing.assert_allclose(np.asarray(trail[0])[-1], u.data.xpos[u.model.body("trunk").id], atol=1e-5)
    assert len(trail[0]) == STEPS
    states = [s[0] for _, s in recording_column(path, "/expert/state", "StateChange:state")]
    assert states[0] == "INITIAL" and states[-1] == expert.state.name


@needs_rerun
def test_the_blueprint_goes_with_the_recording(recorded):
    from awesomedog_gym.experts.rerun_log import recording_views

    views = recording_views(recorded[0])
    kinds = sorted(kind for kind, _ in views.values())
    assert kinds.count("3D") == 1 and kinds.count("TimeSeries") >= 2 and "StateTimeline" in kinds
    origins = {origin for _, origin in views.values()}
    assert {"world/follow", "world/maps/map1", "world/maps/map2", "camera/depth"} <= origins


@needs_rerun
def test_recording_changes_nothing_the_expert_does(recorded):
    path, env, expert, result = recorded
    _, plain, plain_result = lap(None)
    assert plain.on_predict is None and expert.on_predict is None  # detached after the lap
    assert plain.telemetry.commands == expert.telemetry.commands
    assert plain_result.progress == result.progress


def test_the_expert_costs_nothing_without_a_recording():
    """Without a recording the expert never imports rerun (a subprocess: this one may have it loaded)."""
    code = (
        "import sys, gymnasium as gym, awesomedog_gym\n"
        "from awesomedog_gym.experts.expert_policy import ExpertPolicy\n"
        "from awesomedog_gym.metrics import run_episode\n"
        "env = gym.make('AwesomeDog/Parkour-v0', max_episode_steps=20, **ExpertPolicy.env_kwargs())\n"
        "run_episode(env, ExpertPolicy.for_env(env), seed=0)\n"
        "assert 'rerun' not in sys.modules, 'rerun imported'\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr


@pytest.mark.parametrize(
    "argv",
    [
        ["evaluate", "--rerun", "{out}"],
        ["evaluate", "--rerun-serve"],
        ["evaluate", "--suite", "test-easy", "--course-index", "0", "--rerun", "{out}"],
    ],
)
def test_without_rerun_the_cli_says_how_to_install_it(argv, tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "rerun", None)  # import rerun raises ImportError
    code = main([a.format(out=tmp_path / "lap.rrd") for a in argv])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert len(err.splitlines()) == 1 and RERUN_INSTALL_HINT in err, err
    assert not list(tmp_path.iterdir())


@needs_rerun
@pytest.mark.parametrize(
    "argv, message",
    [
        (["--courses", "2"], "--course-index"),
        (["--course-index", "0", "--episodes-per-course", "2"], "one episode"),
        (["--course-index", "0", "--ray"], "--ray"),
    ],
)
def test_a_suite_recording_is_one_episode(argv, message, tmp_path, capsys):
    code = main(["evaluate", "--suite", "test-easy", *argv, "--rerun", str(tmp_path / "lap.rrd")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and message in err, err
    assert not (tmp_path / "lap.rrd").exists()


@needs_rerun
def test_a_suite_record_replays_into_a_recording(tmp_path, capsys):
    from awesomedog_gym.experts.rerun_log import recording_times
    from awesomedog_gym.metrics import read_json

    out, js = tmp_path / "replay.rrd", tmp_path / "replay.json"
    assert (
        main(
            [
                "evaluate",
                "--suite",
                "test-easy",
                "--course-index",
                "1",
                "--seed",
                "4",
                "--max-steps",
                "60",
                "--quiet",
                "--rerun",
                str(out),
                "--json",
                str(js),
            ]
        )
        == 0
    )
    assert f"wrote {out}" in capsys.readouterr().out
    meta, (record,) = read_json(js)
    assert record["seed"] == 5 and record["course"]["suite"] == "test-easy" and record["course"]["index"] == 1
    assert record["steps"] == 60
    times = recording_times(out)
    assert times["/world/dog"].max() == pytest.approx(record["sim_time"])
    assert len(times["/world/cloud"]) == math.ceil(60 / ExpertConfig().perception.map_every)


def _ignore_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # as a background job of a non-interactive shell starts


@needs_rerun
@pytest.mark.parametrize(
    ("stop_signal", "inherit_sigint_ignored"),
    [(signal.SIGINT, True), (signal.SIGTERM, False)],
    ids=["ctrl-c-started-in-background", "sigterm"],
)
def test_serving_streams_the_lap_to_the_web_viewer_until_ctrl_c(tmp_path, stop_signal, inherit_sigint_ignored):
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    out = tmp_path / "served.rrd"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-u",
            "-m",
            "awesomedog_gym.cli",
            "evaluate",
            "--suite",
            "test-easy",
            "--course-index",
            "0",
            "--max-steps",
            "30",
            "--quiet",
            "--rerun-serve",
            "--rerun-port",
            str(port),
            "--rerun",
            str(out),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "RERUN_STRICT": "0", "PYTHONFAULTHANDLER": "1"},  # SIGABRT dumps every thread's stack
        preexec_fn=_ignore_sigint if inherit_sigint_ignored else None,
    )
    try:
        lines = []
        for line in proc.stdout:
            lines.append(line)
            if line.startswith("serving the recording at"):
                break
        url = lines[-1].split(" at ", 1)[1].split(" until")[0]
        assert url.startswith(f"http://localhost:{port}/?url=rerun+http://127.0.0.1:")
        assert any(line.startswith("Rerun web viewer (the lap streams live):") for line in lines)
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=30) as page:
            assert page.status == 200 and b"<html" in page.read().lower()
        assert not out.exists()  # still serving: the file is finished after Ctrl-C
        proc.send_signal(stop_signal)
        try:
            rest, err = proc.communicate(timeout=60)
        except subprocess.TimeoutExpired:
            # The hang this test once reported as an xfail: started in the background, the process had
            # SIGINT ignored and kept serving (its main thread in the serving loop). Where each thread
            # is (faulthandler's dump on SIGABRT) says where a new hang is.
            proc.send_signal(signal.SIGABRT)
            try:
                rest, err = proc.communicate(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
                rest, err = proc.communicate()
            start, end = err.find("Fatal Python error"), err.find("Extension modules")
            threads = err[max(start, 0) : end if end > 0 else len(err)][-3000:]
            pytest.fail(f"evaluate --rerun-serve did not exit within 60 s of {stop_signal!r}; its threads: {threads!r}")
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err
    assert f"wrote {out}" in rest and out.is_file()


@needs_rerun
def test_another_policy_gets_the_env_side_and_its_command(tmp_path):
    from awesomedog_gym.experts.rerun_log import recording_column, recording_times

    out = tmp_path / "scripted.rrd"
    assert (
        main(
            [
                "evaluate",
                "--policy",
                "scripted",
                "--suite",
                "test-easy",
                "--course-index",
                "0",
                "--max-steps",
                "40",
                "--quiet",
                "--rerun",
                str(out),
            ]
        )
        == 0
    )
    times = recording_times(out)
    dt = gym.make("AwesomeDog/Parkour-v0", track="course", depth=False).unwrapped.dt  # the env's control step, s
    np.testing.assert_allclose(times["/command"], np.arange(40) * dt, atol=1e-9)  # at its observations' times
    np.testing.assert_allclose(times["/world/dog"], np.arange(1, 41) * dt, atol=1e-9)
    assert not any(p.startswith(("/expert", "/world/cloud", "/world/plan", "/world/maps")) for p in times)
    _, command = recording_column(out, "/command", "Scalars:scalars")[-1]
    assert command == [1.0, 0.0, 1.0]  # the scripted policy's constant command


def test_a_map_camera_puts_each_cell_under_its_pixel():
    """The top-down pinhole that places a map image: the image's pixel (col, row) lies over the grid cell of
    row ``height - 1 - row`` (to_rgb is north up), at the image's height, whatever the grid's origin."""
    from awesomedog_gym.experts.occupancy_grid import OccupancyGrid
    from awesomedog_gym.experts.rerun_log import MAP_CAMERA_AXES, MAP_CAMERA_HEIGHT, map_camera

    grid = OccupancyGrid(0.05, 40, 30, origin=(-1.3, 2.2))
    z = 0.004
    position, focal = map_camera(grid.origin, grid.width, grid.height, grid.resolution, z)
    cols, rows = np.meshgrid(np.arange(grid.width), np.arange(grid.height))
    x, y = grid.cell_to_world(cols.ravel(), rows.ravel())
    world = np.column_stack([x, y, np.full(x.size, z)])
    optical = (world - position) @ MAP_CAMERA_AXES  # world -> optical frame (the axes are orthonormal columns)
    np.testing.assert_allclose(optical[:, 2], MAP_CAMERA_HEIGHT)  # on the image plane
    u = focal * optical[:, 0] / optical[:, 2] + grid.width / 2
    v = focal * optical[:, 1] / optical[:, 2] + grid.height / 2
    np.testing.assert_allclose(u, cols.ravel() + 0.5, atol=1e-9)  # pixel centres
    np.testing.assert_allclose(v, grid.height - 1 - rows.ravel() + 0.5, atol=1e-9)
    assert np.linalg.det(MAP_CAMERA_AXES) == pytest.approx(1.0)  # a rotation, not a mirror


@pytest.mark.parametrize("yaw", [0.0, -math.pi / 2, 0.7])
def test_a_ramp_mesh_lies_on_the_ramp(yaw):
    from awesomedog_gym.experts.rerun_log import ramp_mesh
    from awesomedog_gym.track import Ramp

    ramp = Ramp("r", 1.0, 2.0, 3.0, 3.6, 0.0, 0.09, yaw)
    verts, tris = ramp_mesh(ramp)
    top = verts[:4]
    inward = top[:, :2] + 1e-6 * (np.asarray(ramp.center) - top[:, :2])  # just inside the footprint
    np.testing.assert_allclose(ramp.height_at(inward[:, 0], inward[:, 1]), top[:, 2], atol=1e-6)
    np.testing.assert_allclose(np.sort(top[:, :2], axis=0), np.sort(ramp.corners(), axis=0), atol=1e-9)
    assert np.all(verts[4:, 2] == 0.0) and tris.max() == 7
