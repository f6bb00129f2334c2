"""Which course each episode of a parkour env runs: one fixed track, a generated pool, or a suite in order.

The env's ``track`` keyword picks the kind (:meth:`CoursePool.from_keywords`):

- a packaged track name, a path to a track file or a :class:`Track`: that one track, every episode;
- ``"generated"`` (with ``difficulty``): a generated course drawn at each reset, as Procgen
  draws levels. The pool is the *training* generator seeds only (``TRAIN_SEEDS``: the
  ``train-<difficulty>`` suite); with ``num_courses`` N > 0 it is
  ``TRAIN_SEEDS[start_course : start_course + N]``, each drawn with probability 1/N;
  with ``num_courses`` 0 it is unlimited: ``TRAIN_SEEDS[start_course:]``. Test courses are
  reached only through their suites;
- ``"suite:<name>"`` (e.g. ``"suite:test-medium"``): the suite's courses in order, the k-th
  cycling reset running index ``(start_course + k) mod len`` (``num_courses`` N > 0:
  ``start_course + (k mod N)``).

An explicit ``course_index`` (the env's ``reset(options={"course_index": i})``) names index
``i`` of the suite (for ``"generated"``: of ``train-<difficulty>``, i.e. generator seed
``TRAIN_SEEDS[i]``), anywhere in the suite, and does not advance the cycle.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable, Hashable
from dataclasses import dataclass
from typing import Generic, TypeVar

import numpy as np

from awesomedog_gym.suites import ORIGINAL, TRAIN_SEEDS, CourseSpec, Suite, difficulties, get_suite
from awesomedog_gym.track import Track

#: ``track`` value that draws generated courses.
GENERATED = "generated"
#: Prefix of a ``track`` value naming a suite.
SUITE_PREFIX = "suite:"


def _count(name: str, value: object) -> int:
    """``value`` as a non-negative int, or ``ValueError`` naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
        raise ValueError(f"{name} must be an integer >= 0, got {value!r}")
    return int(value)


@dataclass(frozen=True)
class CoursePool:
    """The courses of an env (see the module docstring). ``fixed``: the one track when the
    course never changes; otherwise ``suite`` is what is cycled or drawn from (for
    ``generated``, ``train-<difficulty>``) and ``generated`` says whether it is drawn."""

    fixed: Track | None
    suite: Suite | None
    generated: bool
    num_courses: int
    start_course: int

    @classmethod
    def from_keywords(
        cls, track: str | Track, difficulty: str | None = None, num_courses: int = 0, start_course: int = 0
    ) -> "CoursePool":
        """The pool for the env keywords; ``ValueError`` (one line naming the keyword) on bad ones."""
        num_courses = _count("num_courses", num_courses)
        start_course = _count("start_course", start_course)
        is_name = isinstance(track, str)
        generated = is_name and track == GENERATED
        if is_name and track.startswith(SUITE_PREFIX):
            suite = get_suite(track[len(SUITE_PREFIX) :])
        elif generated:
            if difficulty is None:
                raise ValueError(f"track='generated' needs difficulty=, one of {', '.join(difficulties())}")
            if difficulty not in difficulties():
                raise ValueError(f"unknown difficulty {difficulty!r}; difficulties: {', '.join(difficulties())}")
            suite = get_suite(f"train-{difficulty}")
        else:
            if not isinstance(track, (str, Track)):
                raise ValueError(
                    f"track must be a track name, a path, '{GENERATED}', '{SUITE_PREFIX}<name>' or a Track, "
                    f"got {type(track).__name__}"
                )
            if num_courses or start_course:
                raise ValueError(
                    f"num_courses and start_course apply to track='{GENERATED}' or '{SUITE_PREFIX}<name>', "
                    f"not to track={track if is_name else track.name!r}"
                )
        if difficulty is not None and not generated:
            raise ValueError(f"difficulty= applies to track='{GENERATED}' only (a suite has its own); got track={track!r}")
        if not (generated or (is_name and track.startswith(SUITE_PREFIX))):
            return cls(track if isinstance(track, Track) else Track.load(track), None, False, 0, 0)
        n = len(suite)
        if start_course >= n or start_course + num_courses > n:
            last = f"{start_course + num_courses - 1}" if num_courses else f"{start_course}"
            raise ValueError(
                f"start_course={start_course} and num_courses={num_courses} reach course {last}, "
                f"beyond suite {suite.name!r} (0..{n - 1})"
            )
        return cls(None, suite, generated, num_courses, start_course)

    @property
    def varies(self) -> bool:
        """Whether the course can change from one reset to the next."""
        return self.fixed is None and len(self) > 1

    def __len__(self) -> int:
        """How many distinct courses the resets draw or cycle."""
        if self.fixed is not None:
            return 1
        return self.num_courses or len(self.suite) - (self.start_course if self.generated else 0)

    def spec(self, index: int) -> CourseSpec:
        """The course at suite index ``index`` (``SuiteError`` if out of range)."""
        if self.generated:
            self.suite.check_index(index)
            return CourseSpec(generator_seed=TRAIN_SEEDS[index], difficulty=self.suite.difficulty)
        return self.suite.spec(index)

    def chosen(self, index: object) -> CourseSpec:
        """The course a reset names explicitly (``options={"course_index": index}``): index
        ``index`` of the suite, anywhere in it (``ValueError`` on a fixed track, ``SuiteError``
        if out of range)."""
        if self.fixed is not None:
            raise ValueError(
                f"options['course_index'] applies to track='{GENERATED}' or '{SUITE_PREFIX}<name>', "
                f"not to the fixed track {self.fixed.name!r}"
            )
        return self.spec(int(index) if isinstance(index, np.integer) else index)  # type: ignore[arg-type]  (checked there)

    def first(self) -> CourseSpec | None:
        """The course an env holds before its first reset: the pool's first (None for a fixed track)."""
        return None if self.fixed is not None else self.spec(self.start_course)

    def pick(self, cycle: int, rng: np.random.Generator) -> CourseSpec | None:
        """The course of the ``cycle``-th reset (counting from 0): drawn with ``rng`` when generated,
        else the suite's next one. None for a fixed track (it draws nothing from ``rng``)."""
        if self.fixed is not None:
            return None
        if self.generated:
            return self.spec(self.start_course + int(rng.integers(len(self))))
        n = self.num_courses
        index = self.start_course + cycle % n if n else (self.start_course + cycle) % len(self.suite)
        return self.spec(index)

    def fixed_spec(self) -> CourseSpec | None:
        """How records name a fixed track: the original course as ``course/0``, any other track None."""
        if self.fixed is not None and self.fixed.name == ORIGINAL:
            return CourseSpec(suite=ORIGINAL, index=0)
        return None


def course_key(spec: CourseSpec) -> Hashable:
    """What identifies a course's layout: the generator seed and difficulty, or (original) the suite."""
    return (spec.generator_seed, spec.difficulty) if spec.generator_seed is not None else (spec.suite, spec.index)


K = TypeVar("K", bound=Hashable)
V = TypeVar("V")


class LRUCache(Generic[K, V]):
    """At most ``size`` values, the least recently used dropped first (``size`` 0: caches nothing)."""

    def __init__(self, size: int) -> None:
        self.size = _count("cache size", size)
        self._items: OrderedDict[K, V] = OrderedDict()
        self.hits = 0
        self.misses = 0

    def get_or_make(self, key: K, make: Callable[[], V]) -> V:
        if key in self._items:
            self._items.move_to_end(key)
            self.hits += 1
            return self._items[key]
        self.misses += 1
        value = make()
        if self.size:
            self._items[key] = value
            while len(self._items) > self.size:
                self._items.popitem(last=False)
        return value

    def __len__(self) -> int:
        return len(self._items)

    def __contains__(self, key: object) -> bool:
        return key in self._items
