"""Parkour envs on generated courses and suites: which course each reset runs, what follows it, bad keywords."""

import gymnasium as gym
import numpy as np
import pytest

import awesomedog_gym  # noqa: F401
from awesomedog_gym.experts.expert_policy import ExpertPolicy
from awesomedog_gym.metrics import run_episode
from awesomedog_gym.suites import TRAIN_SEEDS, CourseSpec, get_suite
from awesomedog_gym.track import Track
from tests.conftest import flat_track

FAST = {"depth": False}  # most tests need no camera; a reset then costs a compile at most


def _seeds(env, resets, first_seed=None):
    """Generator seeds of ``resets`` resets, the first with ``first_seed``."""
    out = []
    for k in range(resets):
        _, info = env.reset(seed=first_seed if k == 0 else None)
        out.append(info["course"]["generator_seed"])
    return out


def test_same_seed_gives_the_same_course_sequence():
    a = gym.make("AwesomeDog/Parkour-v0", track="generated", difficulty="medium", **FAST)
    b = gym.make("AwesomeDog/Parkour-v0", track="generated", difficulty="medium", **FAST)
    sa, sb = _seeds(a, 6, first_seed=5), _seeds(b, 6, first_seed=5)
    assert sa == sb
    assert len(set(sa)) == 6  # unlimited pool: new courses
    assert _seeds(a, 6, first_seed=6) != sa
    assert all(s in TRAIN_SEEDS for s in sa)  # the generated pool is the training range only


def test_generated_course_is_the_generator_output_and_everything_follows_it():
    env = gym.make("AwesomeDog/Parkour-v0", track="generated", difficulty="easy", depth=(40, 30))
    u = env.unwrapped
    models = set()
    for k in range(3):
        _, info = env.reset(seed=k)
        spec = CourseSpec.from_dict(info["course"])
        assert spec.difficulty == "easy"
        assert u.track.to_json() == spec.track().to_json()
        assert len(u._cone_hit) == len(u.ids.cone_geoms) == len(u.track.cones)
        assert u.model.ngeom == len(u._cone_of_geom) and u.data.model is u.model
        assert u.camera.model is u.model and u.reader.model is u.model
        assert u.progress_tracker.length == pytest.approx(u.track.centerline_length)
        assert u.finish_s == pytest.approx(u.progress_tracker.project(u.track.finish_point))
        x, y = info["true_pose"][:2]
        assert np.hypot(x - u.track.spawn.x, y - u.track.spawn.y) < 1e-9  # spawned on this course's start
        obs, _, _, _, step_info = env.step(np.array([0.5, 0.0, 1.0], dtype=np.float32))
        assert step_info["course"] == info["course"] and np.all(np.isfinite(obs["depth"]))
        models.add(id(u.model))
    assert len(models) == 3


def test_one_course_pool_never_switches():
    env = gym.make("AwesomeDog/Parkour-v0", track="generated", difficulty="hard", num_courses=1, start_course=42, **FAST)
    u = env.unwrapped
    model = u.model
    assert set(_seeds(env, 8, first_seed=0)) == {TRAIN_SEEDS[42]}
    assert u.model is model


def test_three_course_pool_draws_only_those_three():
    env = gym.make("AwesomeDog/Parkour-v0", track="generated", difficulty="medium", num_courses=3, start_course=10, **FAST)
    assert set(_seeds(env, 30, first_seed=1)) == {TRAIN_SEEDS[10], TRAIN_SEEDS[11], TRAIN_SEEDS[12]}
    cache = env.unwrapped._course_cache
    assert cache.misses == 3 and len(cache) == 3  # each compiled once, then taken from the cache


def test_cache_keeps_the_least_recently_used_out():
    env = gym.make("AwesomeDog/Parkour-v0", track="suite:train-easy", num_courses=3, course_cache_size=2, **FAST)
    for _ in range(6):
        env.reset()
    assert env.unwrapped._course_cache.hits == 0  # cycling 3 courses through 2 slots: always the evicted one


def test_suite_cycles_in_order_and_course_index_picks_one():
    env = gym.make("AwesomeDog/Parkour-v0", track="suite:test-easy", start_course=198, **FAST)
    indices = [env.reset()[1]["course"]["index"] for _ in range(3)]
    assert indices == [198, 199, 0]
    _, info = env.reset(options={"course_index": 7})
    assert info["course"] == {
        "suite": "test-easy",
        "index": 7,
        "generator_seed": get_suite("test-easy").generator_seeds[7],
        "difficulty": "easy",
    }
    assert env.unwrapped.track.to_json() == get_suite("test-easy").track(7).to_json()
    assert env.reset()[1]["course"]["index"] == 1  # an explicit pick does not advance the cycle
    limited = gym.make("AwesomeDog/Parkour-v0", track="suite:test-medium", num_courses=2, start_course=3, **FAST)
    assert [limited.reset()[1]["course"]["index"] for _ in range(5)] == [3, 4, 3, 4, 3]


def test_original_course_is_named_and_never_rebuilt():
    env = gym.make("AwesomeDog/Parkour-v0", **FAST)
    u = env.unwrapped
    model, data = u.model, u.data
    for seed in range(3):
        _, info = env.reset(seed=seed)
        assert info["course"] == {"suite": "course", "index": 0}
        assert CourseSpec.from_dict(info["course"]).track().to_json() == u.track.to_json()
    assert u.model is model and u.data is data and u._course_cache.misses == 1
    _, _, _, _, info = env.step(env.action_space.sample())
    assert info["course"] == {"suite": "course", "index": 0}
    custom = gym.make("AwesomeDog/Parkour-v0", track=flat_track(), **FAST)
    assert custom.reset(seed=0)[1]["course"] is None  # a track of no suite has no course name


def test_parkour_joint_switches_course_too():
    env = gym.make("AwesomeDog/ParkourJoint-v0", track="suite:train-medium", **FAST)
    tracks = []
    for _ in range(2):
        env.reset()
        obs, _, _, _, info = env.step(np.zeros(8, dtype=np.float32))
        assert np.all(np.isfinite(obs["proprio"])) and not info["physics_error"]
        tracks.append(env.unwrapped.track.name)
    assert tracks[0] != tracks[1]


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"track": "generated"}, "needs difficulty=, one of easy, medium, hard"),
        ({"track": "generated", "difficulty": "extreme"}, "unknown difficulty 'extreme'; difficulties: easy, medium, hard"),
        ({"track": "course", "difficulty": "easy"}, "difficulty= applies to track='generated' only"),
        ({"track": "suite:test-easy", "difficulty": "easy"}, "difficulty= applies to track='generated' only"),
        ({"track": "generated", "difficulty": "easy", "num_courses": -1}, "num_courses must be an integer >= 0, got -1"),
        ({"track": "generated", "difficulty": "easy", "start_course": 1.5}, "start_course must be an integer >= 0, got 1.5"),
        ({"track": "generated", "difficulty": "easy", "num_courses": True}, "num_courses must be an integer >= 0, got True"),
        ({"track": "course", "num_courses": 3}, "num_courses and start_course apply to track='generated' or 'suite:<name>'"),
        ({"track": "suite:test-easy", "start_course": 199, "num_courses": 2}, "beyond suite 'test-easy' (0..199)"),
        ({"track": "generated", "difficulty": "easy", "start_course": len(TRAIN_SEEDS)}, "beyond suite 'train-easy'"),
        ({"track": "suite:test-nope"}, "unknown suite 'test-nope'; suites: course"),
        ({"track": 3}, "track must be a track name, a path, 'generated', 'suite:<name>' or a Track, got int"),
        ({"track": "suite:test-easy", "course_cache_size": -1}, "cache size must be an integer >= 0"),
    ],
)
def test_bad_keywords_name_the_problem(kwargs, message):
    with pytest.raises(ValueError) as err:
        gym.make("AwesomeDog/Parkour-v0", **FAST, **kwargs)
    assert message in str(err.value) and "\n" not in str(err.value)


@pytest.mark.parametrize(
    "options, message",
    [
        ({"course_index": 200}, "course index 200 out of range for suite 'test-easy' (0..199)"),
        ({"course_index": "3"}, "course index '3' out of range"),
        ({"course_idx": 3}, "unknown reset option(s) 'course_idx'; options: course_index"),
    ],
)
def test_bad_reset_options_name_the_problem(options, message):
    env = gym.make("AwesomeDog/Parkour-v0", track="suite:test-easy", **FAST)
    with pytest.raises(ValueError) as err:
        env.reset(options=options)
    assert message in str(err.value)


def test_course_index_on_a_fixed_track_is_refused():
    env = gym.make("AwesomeDog/Parkour-v0", **FAST)
    with pytest.raises(ValueError, match="applies to track='generated' or 'suite:<name>', not to the fixed track 'course'"):
        env.reset(options={"course_index": 0})


def _expert_matches(expert: ExpertPolicy, track: Track) -> None:
    """The expert's track-dependent parts are those of ``track``."""
    goal = track.finish_point + expert.config.planning.route.goal_offset * np.asarray(track.finish.direction)
    np.testing.assert_allclose(expert.final_goal, goal)
    route = expert.planning.route
    np.testing.assert_allclose(route.points, np.vstack([track.centerline, goal]))
    assert route.progress.length == pytest.approx(route.progress.seg_len.sum())
    assert expert.fsm.initial_yaw == pytest.approx(track.spawn.yaw)
    res = expert.config.perception.resolution
    assert np.allclose(expert.map1.origin, (track.bounds.x_min, track.bounds.y_min), atol=res)
    assert abs(expert.map1.width * res - (track.bounds.x_max - track.bounds.x_min)) <= 2 * res
    assert abs(expert.map1.height * res - (track.bounds.y_max - track.bounds.y_min)) <= 2 * res


def test_expert_follows_the_suite_from_episode_to_episode():
    """metrics.run_episode resets the policy before the env: the expert re-reads the track at its first step,
    and on the new course it drives along the new route (progress along that course's centre line)."""
    env = gym.make("AwesomeDog/Parkour-v0", track="suite:test-easy", max_episode_steps=250, **ExpertPolicy.env_kwargs())
    u = env.unwrapped
    expert = ExpertPolicy.for_env(env)
    seen = []

    def check(obs, action, info):
        if not seen or seen[-1][0] is not u.track:
            _expert_matches(expert, u.track)
            seen.append((u.track, expert.track))

    results = [run_episode(env, expert, seed=k, on_step=check) for k in range(2)]
    assert len(seen) == 2 and seen[0][0].to_json() != seen[1][0].to_json()
    assert all(track is expert_track for track, expert_track in seen)
    assert [r.steps for r in results] == [250, 250] and not any(r.fell for r in results)
    assert results[1].progress > 2.0  # 5 s along the second course's route (about 0.5 m/s past the start)
