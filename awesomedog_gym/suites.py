"""Named, fixed sets of courses: ``course`` (the original), ``train-<level>`` and ``test-<level>``.

A generated course is the pair (generator seed, difficulty) given to
:func:`awesomedog_gym.course_gen.generate_course`. Train and test suites draw their
generator seeds from disjoint ranges (``TRAIN_SEEDS`` and ``TEST_SEEDS``), so no test
course is ever a training course; the test lists are frozen (``tests/test_suites.py``
pins a hash of each test course's JSON), so a change of the generator that would move
the test courses fails the tests instead of silently changing the benchmark.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from awesomedog_gym.track import Track

#: Generator seeds of the training suites (the Procgen-style pool: ``num_courses`` / ``start_course`` index it).
TRAIN_SEEDS = range(0, 100_000)
#: Generator seeds of the test suites: disjoint from TRAIN_SEEDS by construction.
TEST_SEEDS = range(1_000_000_000, 1_000_000_200)
#: The original course's suite name.
ORIGINAL = "course"


class SuiteError(ValueError):
    """An unknown suite, difficulty or course index; the message names it and lists what exists."""


def difficulties() -> tuple[str, ...]:
    """The generator's difficulty levels, easiest first."""
    from awesomedog_gym.course_gen import DIFFICULTIES

    return tuple(DIFFICULTIES)


@dataclass(frozen=True)
class CourseSpec:
    """Which course an episode ran on: a suite and an index in it, or a generator seed and a difficulty.

    ``to_dict`` is what evaluation records carry under ``course``; :meth:`from_dict` and
    :meth:`track` rebuild the course from it, so a failed record can be replayed.
    """

    suite: str | None = None
    index: int | None = None
    generator_seed: int | None = None
    difficulty: str | None = None

    def __post_init__(self) -> None:
        if self.suite is not None:
            suite = get_suite(self.suite)
            if self.index is None:
                raise SuiteError(f"a course of suite {self.suite!r} needs an index")
            suite.check_index(self.index)
            if suite.difficulty is not None:
                object.__setattr__(self, "difficulty", suite.difficulty)
                object.__setattr__(self, "generator_seed", suite.generator_seeds[self.index])
        elif self.generator_seed is None or self.difficulty is None:
            raise SuiteError("a course needs a suite and an index, or a generator seed and a difficulty")
        elif self.difficulty not in difficulties():
            raise SuiteError(f"unknown difficulty {self.difficulty!r}; difficulties: {', '.join(difficulties())}")

    def track(self) -> Track:
        """The course itself."""
        if self.suite == ORIGINAL:
            return Track.load("course")
        from awesomedog_gym.course_gen import generate_course

        return generate_course(int(self.generator_seed), str(self.difficulty))

    @property
    def label(self) -> str:
        """Short name: ``test-medium/3``, ``course/0`` or ``medium@1234``."""
        if self.suite is not None:
            return f"{self.suite}/{self.index}"
        return f"{self.difficulty}@{self.generator_seed}"

    def to_dict(self) -> dict[str, Any]:
        return {
            k: v
            for k, v in (
                ("suite", self.suite),
                ("index", self.index),
                ("generator_seed", self.generator_seed),
                ("difficulty", self.difficulty),
            )
            if v is not None
        }

    @classmethod
    def from_dict(cls, raw: dict[str, Any]) -> "CourseSpec":
        unknown = set(raw) - {"suite", "index", "generator_seed", "difficulty"}
        if unknown:
            raise SuiteError(f"unknown course fields {sorted(unknown)}")
        if raw.get("suite") is not None:
            return cls(suite=raw["suite"], index=raw.get("index"))
        return cls(generator_seed=raw.get("generator_seed"), difficulty=raw.get("difficulty"))


@dataclass(frozen=True)
class Suite:
    """A named, ordered list of courses. ``difficulty`` None: the original course."""

    name: str
    difficulty: str | None
    generator_seeds: range

    def __len__(self) -> int:
        return len(self.generator_seeds) if self.difficulty is not None else 1

    def check_index(self, index: int) -> None:
        if isinstance(index, bool) or not isinstance(index, int) or not 0 <= index < len(self):
            raise SuiteError(f"course index {index!r} out of range for suite {self.name!r} (0..{len(self) - 1})")

    def spec(self, index: int) -> CourseSpec:
        return CourseSpec(suite=self.name, index=index)

    def track(self, index: int) -> Track:
        return self.spec(index).track()


def suite_names() -> list[str]:
    """Every suite name: ``course``, then ``train-<level>`` and ``test-<level>`` for each difficulty."""
    return [ORIGINAL] + [f"{split}-{level}" for level in difficulties() for split in ("train", "test")]


def get_suite(name: str) -> Suite:
    """The suite called ``name`` (:class:`SuiteError` listing the known ones if there is none)."""
    if name == ORIGINAL:
        return Suite(ORIGINAL, None, range(0, 1))
    split, _, level = name.partition("-")
    if split in ("train", "test") and level in difficulties():
        return Suite(name, level, TRAIN_SEEDS if split == "train" else TEST_SEEDS)
    hint = ""
    if split in ("train", "test") and level:
        hint = f" (unknown difficulty {level!r}; difficulties: {', '.join(difficulties())})"
    raise SuiteError(f"unknown suite {name!r}; suites: {', '.join(suite_names())}{hint}")


def parse_course_selection(text: str) -> list[int]:
    """Course indices from ``"N"`` (the first N: 0..N-1), ``"A-B"`` (A..B, both included) or ``"i,j,k"``
    (parts may be ranges: ``"0-2,5"``); a ``ValueError`` names a malformed selection."""
    try:
        if "," not in text and "-" not in text:
            return list(range(int(text)))
        out: list[int] = []
        for part in text.split(","):
            lo, dash, hi = part.partition("-")
            first, last = int(lo), int(hi) if dash else int(lo)
            if first < 0 or last < first:
                raise ValueError
            out.extend(range(first, last + 1))
        return out
    except ValueError:
        raise ValueError(f"course selection {text!r}: expected 'N' (the first N), 'A-B' or 'i,j,k'") from None
