"""Suites: fixed, named course lists; train and test disjoint; the test courses frozen."""

import hashlib
import json
from pathlib import Path

import pytest

from awesomedog_gym.suites import TEST_SEEDS, TRAIN_SEEDS, CourseSpec, SuiteError, get_suite, suite_names

FROZEN = Path(__file__).parent / "data" / "test_suite_hashes.json"


def test_suite_names_cover_every_level_and_split():
    assert suite_names() == ["course", "train-easy", "test-easy", "train-medium", "test-medium", "train-hard", "test-hard"]


def test_train_and_test_seeds_are_disjoint():
    assert max(TRAIN_SEEDS) < min(TEST_SEEDS)
    assert set(get_suite("train-medium").generator_seeds).isdisjoint(get_suite("test-medium").generator_seeds)


def _rounded(value):
    """Every float of a track's JSON rounded to 1e-9 (a nanometre, a nano-radian): the full-precision
    hashes pinned on one machine differed on another for 80-93 of each suite's 200 courses with the
    same code and package versions (math kernels may differ by CPU in their last bits); a course that
    moves by a millimetre still changes its hash."""
    if isinstance(value, float):
        return round(value, 9) + 0.0  # + 0.0: -0.0 and 0.0 hash alike
    if isinstance(value, list):
        return [_rounded(v) for v in value]
    if isinstance(value, dict):
        return {k: _rounded(v) for k, v in value.items()}
    return value


def course_hash(track) -> str:
    """The first 16 hex digits of the SHA-256 of the track's JSON with its floats rounded to 1e-9."""
    canonical = json.dumps(_rounded(json.loads(track.to_json())), sort_keys=True)
    return hashlib.sha256(canonical.encode()).hexdigest()[:16]


def test_a_course_hash_ignores_the_last_bits_of_a_float_but_not_a_millimetre():
    from awesomedog_gym.track import Track

    track = get_suite("test-easy").track(0)
    data = json.loads(track.to_json())
    data["spawn"]["x"] *= 1 + 1e-15
    assert course_hash(Track.from_json(json.dumps(data))) == course_hash(track)
    data["spawn"]["x"] += 0.001
    assert course_hash(Track.from_json(json.dumps(data))) != course_hash(track)


@pytest.mark.parametrize("name", ["test-easy", "test-medium", "test-hard"])
def test_test_courses_are_frozen(name):
    """A generator change that moves a test course fails here: the benchmark must not drift silently.
    (Regenerate tests/data/test_suite_hashes.json only with a new suite version.)"""
    pinned = json.loads(FROZEN.read_text())[name]
    suite = get_suite(name)
    assert len(suite) == len(pinned) == 200
    got = [course_hash(suite.track(i)) for i in range(len(suite))]
    changed = [i for i, (a, b) in enumerate(zip(got, pinned)) if a != b]
    assert not changed, f"{name}: courses {changed[:10]} changed"


def test_course_spec_round_trip_and_label():
    spec = get_suite("test-hard").spec(7)
    assert spec.generator_seed == TEST_SEEDS[7] and spec.difficulty == "hard" and spec.label == "test-hard/7"
    again = CourseSpec.from_dict(json.loads(json.dumps(spec.to_dict())))
    assert again == spec and again.track().to_json() == spec.track().to_json()
    free = CourseSpec(generator_seed=12, difficulty="easy")
    assert free.label == "easy@12" and CourseSpec.from_dict(free.to_dict()) == free
    assert get_suite("course").track(0).name == "course" and len(get_suite("course")) == 1


@pytest.mark.parametrize(
    "make, word",
    [
        (lambda: get_suite("test-extreme"), "unknown suite 'test-extreme'"),
        (lambda: get_suite("valid-easy"), "unknown suite"),
        (lambda: get_suite("test-easy").spec(200), "out of range"),
        (lambda: get_suite("test-easy").spec(-1), "out of range"),
        (lambda: CourseSpec(generator_seed=1, difficulty="extreme"), "unknown difficulty 'extreme'"),
        (lambda: CourseSpec(suite="test-easy"), "needs an index"),
        (lambda: CourseSpec.from_dict({"suite": "test-easy", "index": 0, "colour": 1}), "unknown course fields"),
    ],
)
def test_bad_suite_input_names_the_problem(make, word):
    with pytest.raises(SuiteError, match=word):
        make()
