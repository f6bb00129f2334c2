"""A fingerprint of what a restructure must not change, and a comparison of two fingerprints.

    .venv/bin/python benchmarks/refactor_fingerprint.py record before.json      # on the old code
    .venv/bin/python benchmarks/refactor_fingerprint.py record after.json       # on the new code
    .venv/bin/python benchmarks/refactor_fingerprint.py compare before.json after.json

``record`` runs, and stores hashes (and the lap JSONs without their wall times) of:

- ``lap:course``: the expert's laps as ``awesomedog evaluate --policy expert --track course
  --episodes 2 --seed 0 --start-jitter 0.1 --start-jitter-deg 10`` writes them;
- ``lap:suite``: the expert's lap on the first course of ``suite:test-medium`` (seed 0);
- ``laps:<suite>[:drift]``: the expert's laps on the first ``--suite-laps`` courses (default 10) of
  ``train-medium``, ``train-hard`` and ``train-medium`` with odometry drift 0.03 m/m, start jitter
  0.1 m / 10 deg, one hash per lap (so ``compare`` names the courses that moved): the climbs, the
  stair and the registration that the course's two laps do not all reach (four laps once hashed
  the same while a suite lap moved in its last bits);
- ``expert_actions:*``: the largest amplitude the expert commanded on those laps (the action
  box and the gait's clip must agree on every command it sends);
- ``walk:*``: 300 steps of Walk-v0 under seeded random actions, in four configurations that
  together reach every reward term, every observation field, domain randomisation, falls and
  resets: the hashes of the observations, rewards, flags and infos;
- ``parkour:*``: 300 steps of Parkour-v0 (random commands inside the gait's limits, depth on)
  and ParkourJoint-v0 (random joint actions, odometry noise, jitter), and 40 resets over
  generated courses;
- ``divergence:*``: each env made to diverge (velocities of 1e12) in the first step of an
  episode and in its fourth: whether the step reports it, the step's sim time and hashes;
- ``gait_sim:*``: ``gait_sim.simulate`` runs of the scripted gait (straight, turning, a line
  follower, a step) and of random joint-target "gaits" that fall, each run's trajectory hash
  and fall time;
- ``train:*``: ``awesomedog train gait --algo ppo --timesteps 2048 --seed 0 --n-envs 1`` and
  ``awesomedog train residual --algo ppo --timesteps 2048 --seed 0 --n-envs 4 --vec dummy``:
  the hash of every policy tensor of ``model.zip``.

``compare`` prints one row per entry (same / DIFFERENT) and exits 1 if any differs.
``--skip-laps`` and ``--skip-train`` leave out the slow parts (about 10 and 2 minutes on 2 cores;
the suite laps about 1 minute per 10 laps on 2 cores, ``--suite-laps 0`` leaves them out).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

WALL_KEYS = ("wall_time", "real_time_factor", "provenance", "train_wall_s")
STEPS = 300


def _digest(parts) -> str:
    h = hashlib.sha256()
    for p in parts:
        h.update(p if isinstance(p, bytes) else str(p).encode())
    return h.hexdigest()[:16]


def _value_bytes(v: Any) -> bytes:
    """A canonical byte string of a value (numpy bools as Python bools: values, not types, are compared)."""
    if isinstance(v, np.bool_):
        v = bool(v)
    if isinstance(v, (str, bool, type(None), int)):
        return repr(v).encode()
    if isinstance(v, dict):
        return b"{" + b",".join(k.encode() + b":" + _value_bytes(v[k]) for k in sorted(v)) + b"}"
    if isinstance(v, (list, tuple)):
        return b"[" + b",".join(_value_bytes(x) for x in v) + b"]"
    a = np.asarray(v)
    return str(a.dtype).encode() + a.tobytes()


def _strip_wall(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {k: _strip_wall(v) for k, v in obj.items() if k not in WALL_KEYS}
    if isinstance(obj, list):
        return [_strip_wall(v) for v in obj]
    return obj


class _Hasher:
    """Separate running hashes of observations, rewards, flags and infos of one rollout."""

    def __init__(self) -> None:
        self.h = {k: hashlib.sha256() for k in ("obs", "reward", "flags", "info")}
        self.resets = 0
        self.falls = 0
        self.physics_errors = 0

    def add(self, obs: Any, reward: float | None, terminated: bool, truncated: bool, info: dict) -> None:
        self.h["obs"].update(_value_bytes(obs))
        self.h["reward"].update(_value_bytes(np.float64(reward if reward is not None else np.nan)))
        self.h["flags"].update(_value_bytes((bool(terminated), bool(truncated))))
        self.h["info"].update(_value_bytes(info))
        self.falls += bool(info.get("fallen")) and bool(terminated)
        self.physics_errors += bool(info.get("physics_error"))

    def result(self) -> dict[str, Any]:
        return {
            **{k: v.hexdigest()[:16] for k, v in self.h.items()},
            "resets": self.resets,
            "falls": self.falls,
            "physics_errors": self.physics_errors,
        }


def _rollout(env, actions: np.ndarray, seed: int) -> dict[str, Any]:
    hasher = _Hasher()
    obs, info = env.reset(seed=seed)
    hasher.add(obs, None, False, False, info)
    for a in actions:
        obs, reward, terminated, truncated, info = env.step(a)
        hasher.add(obs, reward, terminated, truncated, info)
        if terminated or truncated:
            hasher.resets += 1
            obs, info = env.reset(seed=seed + hasher.resets)
            hasher.add(obs, None, False, False, info)
    env.close()
    return hasher.result()


def record_divergence() -> dict[str, Any]:
    """Each env diverged on purpose (velocities of 1e12) in the first step of an episode and in a later one."""
    import gymnasium as gym

    import awesomedog_gym  # noqa: F401

    envs = {
        "walk": ("AwesomeDog/Walk-v0", {}, np.zeros(8)),
        "parkour": ("AwesomeDog/Parkour-v0", {"depth": False}, np.array([0.5, 0.0, 1.0])),
        "parkour_joint": ("AwesomeDog/ParkourJoint-v0", {"depth": False}, np.zeros(8)),
    }
    out = {}
    for name, (env_id, kw, action) in envs.items():
        for before in (0, 3):
            env = gym.make(env_id, **kw)
            hasher = _Hasher()
            obs, info = env.reset(seed=0)
            for _ in range(before):
                env.step(action.astype(np.float32))
            env.unwrapped.data.qvel[:] = 1e12
            obs, reward, terminated, truncated, info = env.step(action.astype(np.float32))
            hasher.add(obs, reward, terminated, truncated, info)
            out[f"divergence:{name}_after_{before}_steps"] = {
                **hasher.result(),
                "terminated": bool(terminated),
                "sim_time": float(info["sim_time"]),
            }
            env.close()
    return out


def record_walk() -> dict[str, Any]:
    import gymnasium as gym

    import awesomedog_gym  # noqa: F401

    configs = {
        "walk:flat": {},
        "walk:steps_joint": {"terrain": "steps", "n_terrains": 3, "terrain_seed": 5},
        "walk:mix_residual_dr_all_fields": {
            "terrain": "mix",
            "n_terrains": 3,
            "terrain_seed": 1,
            "residual": True,
            "domain_randomization": True,
            "observe_foot_contact": True,
            "observe_height_scan": True,
            "observe_yaw_rate_cycle": True,
            "foot_clearance_weight": 1.0,
            "speed_error_weight": 4.0,
            "yaw_rate_error_weight": 0.2,
            "yaw_rate_error_cycle_weight": 0.3,
            "yaw_rate_shortfall_cycle_weight": 0.3,
            "command_interval": 1.0,
        },
        "walk:slopes_residual_large": {"terrain": "slopes", "n_terrains": 2, "residual": True, "residual_scale": 0.6},
    }
    out = {}
    for name, kw in configs.items():
        rng = np.random.default_rng(0)
        actions = rng.uniform(-1.0, 1.0, (STEPS, 8)).astype(np.float32)
        if "residual" in kw and "large" not in name:
            actions *= 0.3
        out[name] = _rollout(gym.make("AwesomeDog/Walk-v0", **kw), actions, seed=0)
    return out


def record_parkour() -> dict[str, Any]:
    import gymnasium as gym

    import awesomedog_gym  # noqa: F401
    from awesomedog_gym.gait import AMPLITUDE_RANGE, SPEED_RANGE, TURN_RANGE

    out = {}
    rng = np.random.default_rng(1)
    low = np.array([SPEED_RANGE[0], TURN_RANGE[0], AMPLITUDE_RANGE[0]])
    high = np.array([SPEED_RANGE[1], TURN_RANGE[1], AMPLITUDE_RANGE[1]])
    commands = np.repeat(rng.uniform(low, high, (STEPS // 25, 3)), 25, axis=0).astype(np.float32)
    out["parkour:commands_depth"] = _rollout(
        gym.make("AwesomeDog/Parkour-v0", depth=(32, 24), depth_every=2, start_jitter=(0.1, 0.2), reset_noise_scale=0.02),
        commands,
        seed=3,
    )
    actions = np.random.default_rng(2).uniform(-1.0, 1.0, (STEPS, 8)).astype(np.float32)
    out["parkour_joint:random"] = _rollout(
        gym.make(
            "AwesomeDog/ParkourJoint-v0",
            depth=False,
            odometry_noise=0.05,
            odometry_yaw_noise=0.02,
            start_jitter=(0.1, 0.2),
            reset_noise_scale=0.05,
        ),
        actions,
        seed=4,
    )
    env = gym.make("AwesomeDog/Parkour-v0", track="generated", difficulty="easy", num_courses=3, depth=False)
    hasher = _Hasher()
    for i in range(40):
        obs, info = env.reset(seed=i)
        hasher.add(obs, None, False, False, info)
        obs, reward, terminated, truncated, info = env.step(np.array([0.5, 1.0, 1.0], dtype=np.float32))
        hasher.add(obs, reward, terminated, truncated, info)
    env.close()
    out["parkour:generated_resets"] = hasher.result()
    return out


class _RandomTargets:
    """A "gait" of random joint targets around the standing pose (it falls: for the fall rule)."""

    def __init__(self, seed: int, scale: float) -> None:
        self.seed, self.scale = seed, scale
        self.reset()

    def reset(self) -> None:
        self.rng = np.random.default_rng(self.seed)

    def targets(self, command, state):
        from awesomedog_gym.robot import DEFAULT_POSE

        return DEFAULT_POSE + self.scale * self.rng.uniform(-1.0, 1.0, 8)


def record_gait_sim() -> dict[str, Any]:
    import math

    from awesomedog_gym.gait import ScriptedGait
    from awesomedog_gym.gait_sim import flat_track, line_follower, simulate
    from awesomedog_gym.track import Track
    from awesomedog_gym.world import build_world

    flat, _ = build_world(flat_track())
    course_track = Track.load("course")
    course, _ = build_world(course_track)
    runs = {
        "gait_sim:straight": (flat, ScriptedGait(), (0.8, 0.0, 1.0), 4.0, (0.0, 0.0, 0.0), None),
        "gait_sim:turn": (flat, ScriptedGait(), (0.4, 3.0, 1.2), 4.0, (1.0, -2.0, 0.7), None),
        "gait_sim:line_follower": (flat, ScriptedGait(), line_follower((0.0, 0.0), math.pi / 2, 0.6), 5.0, (0.2, 0.0, 1.4), None),
        "gait_sim:course_step": (
            course,
            ScriptedGait(),
            (1.0, 0.0, 1.4),
            4.0,
            (course_track.spawn.x, course_track.spawn.y, course_track.spawn.yaw),
            course_track,
        ),
    }
    for i in range(12):
        runs[f"gait_sim:random_targets_{i}"] = (
            flat,
            _RandomTargets(i, 0.4 + 0.1 * i),
            (0.0, 0.0, 1.0),
            4.0,
            (0.0, 0.0, 0.0),
            None,
        )
    out = {}
    for name, (model, gait, cmd, seconds, pose, track) in runs.items():
        r = simulate(model, gait, cmd, seconds, start_pose=pose, track=track)
        out[name] = {
            "trajectory": _digest([_value_bytes([r.time, r.xyz, r.yaw, r.roll, r.pitch, r.height])]),
            "fell": bool(r.fell),
            "fall_time": r.fall_time,
            "samples": len(r.time),
        }
    return out


def _cli(*args: str) -> None:
    subprocess.run(
        [sys.executable, "-c", "import sys; from awesomedog_gym.cli import main; sys.exit(main())", *args],
        check=True,
        stdout=subprocess.DEVNULL,
    )


def record_laps(tmp: Path) -> dict[str, Any]:
    out = {}
    for name, args in (
        (
            "lap:course",
            ["--track", "course", "--episodes", "2", "--seed", "0", "--start-jitter", "0.1", "--start-jitter-deg", "10"],
        ),
        ("lap:suite", ["--track", "suite:test-medium", "--episodes", "1", "--seed", "0"]),
    ):
        path = tmp / f"{name.replace(':', '_')}.json"
        _cli("evaluate", "--policy", "expert", *args, "--quiet", "--json", str(path))
        lap = _strip_wall(json.loads(path.read_text()))
        out[name] = {"hash": _digest([json.dumps(lap, sort_keys=True)]), "json": lap}
    out.update(record_expert_amplitude())
    return out


#: (suite, odometry drift m/m) of the ``laps:*`` entries.
SUITE_LAPS = (("train-medium", 0.0), ("train-hard", 0.0), ("train-medium", 0.03))


def record_suite_laps(tmp: Path, courses: int, workers: int) -> dict[str, Any]:
    """One entry per (suite, drift) of :data:`SUITE_LAPS`: the hash of each of its first ``courses``
    laps (the lap's JSON record without wall times), keyed by course index."""
    out = {}
    for suite, drift in SUITE_LAPS:
        name = f"laps:{suite}" + (":drift" if drift else "")
        path = tmp / f"{name.replace(':', '_')}.json"
        noise = ["--odometry-noise", str(drift)] if drift else []
        _cli(
            "evaluate",
            "--policy",
            "expert",
            "--suite",
            suite,
            "--courses",
            str(courses),
            "--workers",
            str(workers),
            "--seed",
            "0",
            "--start-jitter",
            "0.1",
            "--start-jitter-deg",
            "10",
            *noise,
            "--quiet",
            "--json",
            str(path),
        )
        episodes = _strip_wall(json.loads(path.read_text())["episodes"])
        out[name] = {str(e["course"]["index"]): _digest([json.dumps(e, sort_keys=True)]) for e in episodes}
    return out


def record_expert_amplitude() -> dict[str, Any]:
    """The largest and smallest command the expert sent on the two lap settings (raw, before any clip)."""
    import math

    import gymnasium as gym

    import awesomedog_gym  # noqa: F401
    from awesomedog_gym.experts.expert_policy import ExpertConfig, ExpertPolicy
    from awesomedog_gym.metrics import run_episode

    out = {}
    config = ExpertConfig()
    for name, kw, seeds in (
        ("expert_actions:course", {"track": "course", "start_jitter": (0.1, math.radians(10))}, (0, 1)),
        ("expert_actions:suite", {"track": "suite:test-medium"}, (0,)),
    ):
        env = gym.make("AwesomeDog/Parkour-v0", **kw, **ExpertPolicy.env_kwargs(config))
        expert = ExpertPolicy.for_env(env, config=config)
        sent: list[np.ndarray] = []
        for s in seeds:
            run_episode(env, expert, seed=s, on_step=lambda obs, action, info: sent.append(np.asarray(action, dtype=float)))  # noqa: B023 (called within this iteration)
        a = np.array(sent)
        out[name] = {"max": a.max(axis=0).tolist(), "min": a.min(axis=0).tolist(), "steps": len(a)}
        env.close()
    return out


def _policy_hash(model_zip: Path) -> str:
    import io
    import zipfile

    import torch

    with zipfile.ZipFile(model_zip) as z:
        state = torch.load(io.BytesIO(z.read("policy.pth")), map_location="cpu", weights_only=True)
    return _digest([k.encode() + state[k].numpy().tobytes() for k in sorted(state)])


def record_train(tmp: Path) -> dict[str, Any]:
    out = {}
    for task, extra in (("gait", ["--n-envs", "1"]), ("residual", ["--n-envs", "4", "--vec", "dummy"])):
        run = tmp / task
        _cli(
            "train",
            task,
            "--algo",
            "ppo",
            "--timesteps",
            "2048",
            "--seed",
            "0",
            *extra,
            "--no-eval",
            "--quiet",
            "--out",
            str(run),
        )
        out[f"train:{task}_ppo"] = {"policy_tensors": _policy_hash(run / "model.zip")}
    return out


def record(path: Path, skip_laps: bool, skip_train: bool, suite_laps: int = 10, workers: int = 2) -> None:
    result: dict[str, Any] = {}
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        for part in (record_walk, record_parkour, record_divergence, record_gait_sim):
            print(f"recording {part.__name__[7:]} ...", file=sys.stderr)
            result.update(part())
        if not skip_train:
            print("recording training runs ...", file=sys.stderr)
            result.update(record_train(tmp))
        if not skip_laps:
            print("recording expert laps ...", file=sys.stderr)
            result.update(record_laps(tmp))
        if suite_laps and not skip_laps:
            print(f"recording {suite_laps} laps on each of {len(SUITE_LAPS)} suite settings ...", file=sys.stderr)
            result.update(record_suite_laps(tmp, suite_laps, workers))
    from awesomedog_gym.provenance import provenance

    result["_provenance"] = provenance()
    tmp_path = path.with_name(path.name + ".tmp")
    tmp_path.write_text(json.dumps(result, indent=1, default=float))
    tmp_path.replace(path)
    print(f"wrote {path}")


def compare(a_path: Path, b_path: Path) -> int:
    a, b = json.loads(a_path.read_text()), json.loads(b_path.read_text())
    keys = [k for k in a if not k.startswith("_") and k in b]
    width = max(len(k) for k in keys)
    differ = 0
    for k in keys:
        same = a[k] == b[k]
        differ += not same
        print(f"{k:<{width}}  {'same' if same else 'DIFFERENT'}")
        if not same and isinstance(a[k], dict):
            for f in a[k]:
                if a[k][f] != b[k].get(f):
                    print(f"{'':<{width}}    {f}: {json.dumps(a[k][f])[:200]} -> {json.dumps(b[k].get(f))[:200]}")
    only = sorted((set(a) ^ set(b)) - {"_provenance"})
    if only:
        print(f"in one fingerprint only: {', '.join(only)}")
    print(
        f"{len(keys) - differ} of {len(keys)} entries the same (commits {a.get('_provenance', {}).get('commit')} -> "
        f"{b.get('_provenance', {}).get('commit')})"
    )
    return 1 if differ else 0


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("record")
    r.add_argument("out", type=Path)
    r.add_argument("--skip-laps", action="store_true")
    r.add_argument("--skip-train", action="store_true")
    r.add_argument("--suite-laps", type=int, default=10, help="courses per suite setting of the laps:* entries (0: none)")
    r.add_argument("--workers", type=int, default=2, help="processes for the suite laps")
    c = sub.add_parser("compare")
    c.add_argument("before", type=Path)
    c.add_argument("after", type=Path)
    args = p.parse_args()
    if args.cmd == "record":
        if args.suite_laps < 0 or args.workers < 1:
            p.error(f"--suite-laps must be >= 0 and --workers >= 1, got {args.suite_laps} and {args.workers}")
        record(args.out, args.skip_laps, args.skip_train, args.suite_laps, args.workers)
        return 0
    return compare(args.before, args.after)


if __name__ == "__main__":
    sys.exit(main())
