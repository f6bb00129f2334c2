"""Evaluation over suites of courses, in parallel processes on one machine or on a Ray cluster.

A run (:class:`SuiteRun`) is a list of :class:`EvalJob`, one per (course, episode), holding only
configs and seeds, never models: :func:`run_job` builds the course, the env and the policy inside
the worker and returns one episode record, :meth:`~awesomedog_gym.metrics.EpisodeResult.to_dict`
plus ``job`` (its index in the run), ``course`` (:meth:`CourseSpec.to_dict`, enough to rebuild
and replay the course) and ``episode`` (its number on that course).

Episode seeds: ``seed + course index + episode * EPISODE_SEED_STRIDE``, so episode 0 of course 3
of a run with ``--seed S`` has seed ``S + 3`` whatever else the run holds (several suites in one
run give course ``i`` of each the same seed), and a replay of one course gets its record again.

Runners (``on_record(record)`` is called in the calling process as each record arrives):

- :func:`run_local`: worker processes on this machine (default: one per usable core). A worker
  that dies mid-course (killed, out of memory) is reported and replaced and its course re-run;
  the other workers go on undisturbed (the pool knows which job each worker holds).
- :func:`run_ray`: one Ray task per job (``max_retries=1``: a task whose worker or node dies is
  re-run by Ray), on the cluster at ``address`` or on a local one.

Either way a job is tried at most :data:`MAX_ATTEMPTS` times (a Python exception counts like a
death); a job that fails every time gives an error record (:func:`error_record`, with the message
under ``error``), never a missing one. Each worker runs single-threaded (torch, OpenMP, OpenBLAS):
the parallelism is the workers.
"""

from __future__ import annotations

import contextlib
import math
import multiprocessing as mp
import os
import signal
import sys
from collections import deque
from dataclasses import asdict, dataclass, field
from multiprocessing.connection import wait
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator

from awesomedog_gym.suites import TRAIN_SEEDS, CourseSpec, SuiteError, get_suite
from awesomedog_gym.train.policies import COMMAND_ENV_ID, PolicySpec

#: Seed offset between episodes on one course: the largest suite's size (the training suites'
#: generator seed range), so no two (course, episode) pairs of a run share a seed.
EPISODE_SEED_STRIDE = len(TRAIN_SEEDS)
#: Tries per job: the first, and one re-run after a worker death or an exception (issue 20: "re-run once").
MAX_ATTEMPTS = 2
#: The courses a suite evaluation runs per suite unless told (the benchmark's 100 courses per level).
DEFAULT_COURSES = 100
#: Environment of every worker: one thread for OpenMP, OpenBLAS and MKL (the workers are the parallelism).
THREAD_ENV = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}

OnRecord = Callable[[dict[str, Any]], None]
Report = Callable[[str], None]


# ----------------------------------------------------------------------------- jobs
@dataclass(frozen=True)
class FaultInjection:
    """A fault a job raises on purpose, to test the runners' fault handling.

    On each of its first ``attempts`` attempts the job, after ``after_steps`` env steps (mid-course),
    dies (``kind="kill"``: SIGKILL to its own process, as a killed worker or a lost node) or raises
    (``kind="raise"``: a RuntimeError). Attempts are counted by files in ``marker_dir``, which every
    worker must see (one machine, or a shared folder)."""

    marker_dir: str
    kind: str = "kill"
    attempts: int = 1
    after_steps: int = 10

    def __post_init__(self) -> None:
        if self.kind not in ("kill", "raise"):
            raise ValueError(f"fault kind must be 'kill' or 'raise', got {self.kind!r}")

    def arm(self, job_index: int) -> bool:
        """Count this attempt; True if it is one that must fail."""
        d = Path(self.marker_dir)
        d.mkdir(parents=True, exist_ok=True)
        for attempt in range(1000):
            try:
                os.close(os.open(d / f"job{job_index}-attempt{attempt}", os.O_CREAT | os.O_EXCL | os.O_WRONLY))
            except FileExistsError:
                continue
            return attempt < self.attempts
        return False

    def trigger(self) -> None:
        if self.kind == "kill":
            os.kill(os.getpid(), signal.SIGKILL)
        raise RuntimeError("injected fault")


@dataclass(frozen=True)
class EvalJob:
    """One episode to run: only configs and seeds (it travels to a worker process or a Ray node).

    ``course``: a :meth:`CourseSpec.to_dict`; ``episode``: its number on the course; ``seed``: the
    env's reset seed; ``policy``: a spec of :mod:`awesomedog_gym.train.policies`; ``env_kwargs``:
    JSON-able env keywords (the course comes from ``course``); ``expert_config``: ExpertConfig field
    overrides (the expert only); ``gait``/``gait_fallback``: a saved gait the expert drives;
    ``max_steps``: cap the episode at this many control steps (None: the env's lap limit)."""

    index: int
    course: dict[str, Any]
    episode: int
    seed: int
    policy: str = "expert"
    env_id: str = COMMAND_ENV_ID
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    expert_config: dict[str, Any] = field(default_factory=dict)
    gait: str | None = None
    gait_fallback: str = ""
    max_steps: int | None = None
    fault: FaultInjection | None = None

    @property
    def label(self) -> str:
        return CourseSpec.from_dict(self.course).label + (f" episode {self.episode}" if self.episode else "")


def episode_seed(seed: int, course_index: int, episode: int) -> int:
    """The reset seed of ``episode`` on the course at ``course_index`` of a run with base ``seed``."""
    return int(seed) + int(course_index) + int(episode) * EPISODE_SEED_STRIDE


#: (m, rad): the start jitter the README's suite tables are measured under (0.1 m, 10 deg).
REPORT_JITTER = (0.1, math.radians(10.0))


@dataclass(frozen=True)
class SuiteRun:
    """What a suite evaluation runs; its :meth:`to_dict` goes into the result JSON's meta, and a
    resume must give the same one.

    ``suites``: suite names; ``courses``: the first N courses of each (None: ``DEFAULT_COURSES``, or
    the whole suite where it is smaller); ``course_index``: only this course of each suite (a replay);
    ``episodes_per_course``: episodes on each course (seeds: :func:`episode_seed`); the other fields
    as :class:`EvalJob`."""

    suites: tuple[str, ...]
    courses: int | None = None
    course_index: int | None = None
    episodes_per_course: int = 1
    seed: int = 0
    policy: str = "expert"
    env_id: str = COMMAND_ENV_ID
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    expert_config: dict[str, Any] = field(default_factory=dict)
    gait: str | None = None
    gait_fallback: str = ""
    max_steps: int | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "suites", tuple(self.suites))
        if not self.suites:
            raise SuiteError("no suite given")
        if self.courses is not None and self.course_index is not None:
            raise ValueError("--courses and --course-index: give one (a course index runs that course alone)")
        if self.courses is not None and (isinstance(self.courses, bool) or not isinstance(self.courses, int) or self.courses < 1):
            raise ValueError(f"--courses must be >= 1, got {self.courses}")
        for name in self.suites:
            suite = get_suite(name)
            if self.course_index is not None:
                suite.check_index(self.course_index)
            elif self.courses is not None and self.courses > len(suite):
                raise SuiteError(f"--courses {self.courses}: suite {name!r} has {len(suite)} course(s)")
        if self.episodes_per_course < 1:
            raise ValueError(f"--episodes-per-course must be >= 1, got {self.episodes_per_course}")
        if self.max_steps is not None and self.max_steps < 1:
            raise ValueError(f"--max-steps must be >= 1, got {self.max_steps}")
        if PolicySpec.parse(self.policy).kind != "expert" and (self.expert_config or self.gait or self.gait_fallback):
            raise ValueError("--gait, --gait-fallback and --expert-config go with --policy expert")
        if self.gait_fallback and not self.gait:
            raise ValueError("--gait-fallback goes with --gait")

    def course_indices(self, suite: str) -> range:
        if self.course_index is not None:
            return range(self.course_index, self.course_index + 1)
        return range(self.courses if self.courses is not None else min(DEFAULT_COURSES, len(get_suite(suite))))

    def jobs(self, fault: Callable[[int], FaultInjection | None] | None = None) -> list[EvalJob]:
        """Every job of the run, suite by suite, course by course, episode by episode; ``fault``
        (tests): the fault to inject into the job of each index, or None."""
        out: list[EvalJob] = []
        for name in self.suites:
            for i in self.course_indices(name):
                course = CourseSpec(suite=name, index=i).to_dict()
                for e in range(self.episodes_per_course):
                    n = len(out)
                    out.append(
                        EvalJob(
                            n,
                            course,
                            e,
                            episode_seed(self.seed, i, e),
                            self.policy,
                            self.env_id,
                            dict(self.env_kwargs),
                            dict(self.expert_config),
                            self.gait,
                            self.gait_fallback,
                            self.max_steps,
                            fault(n) if fault else None,
                        )
                    )
        return out

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["suites"] = list(self.suites)
        return d

    @classmethod
    def from_dict(cls, raw: dict[str, Any]) -> "SuiteRun":
        return cls(**{**raw, "suites": tuple(raw["suites"])})


# ----------------------------------------------------------------------------- one job
def report_lap_job(
    suite: str, index: int, seed: int = 0, odometry_noise: float = 0.0, expert_config: dict[str, Any] | None = None
) -> EvalJob:
    """The expert's lap of course ``index`` of ``suite`` as the README's suite tables run it: the job
    of ``awesomedog evaluate --suite SUITE --course-index INDEX --seed SEED`` at start jitter
    :data:`REPORT_JITTER`, for replaying one of their laps with an observer
    (``benchmarks/failure_census.py``, ``benchmarks/lap_trace.py``)."""
    kwargs: dict[str, Any] = {"start_jitter": list(REPORT_JITTER)}
    if odometry_noise:
        kwargs["odometry_noise"] = odometry_noise
    run = SuiteRun((suite,), course_index=index, seed=seed, env_kwargs=kwargs, expert_config=dict(expert_config or {}))
    return run.jobs()[0]


def error_record(job: EvalJob, message: str, attempts: int) -> dict[str, Any]:
    """The record of a job that failed ``attempts`` times: its identity and the last failure's message."""
    return {
        "job": job.index,
        "course": dict(job.course),
        "episode": job.episode,
        "seed": job.seed,
        "error": message,
        "attempts": attempts,
    }


def job_in_worker(job: EvalJob) -> dict[str, Any]:
    """:func:`run_job` in a runner's worker process, single-threaded: the worker's environment has
    ``THREAD_ENV`` (OpenMP, OpenBLAS, MKL; torch reads ``OMP_NUM_THREADS`` when a job first imports
    it), and a torch already imported is set to one thread (``torch.set_num_threads``)."""
    torch = sys.modules.get("torch")  # loaded by an SB3 model or gait; not imported for the expert alone
    if torch is not None and torch.get_num_threads() != 1:
        torch.set_num_threads(1)
    return run_job(job)


def run_job(job: EvalJob, observe: Callable[[Any, Any], Any] | None = None) -> dict[str, Any]:
    """Run one job here and return its episode record (see the module docstring). Pure: everything
    comes from ``job``; the course, env and policy are built here and closed after. ``observe(env,
    policy)``, called once they are built, may return an ``on_step`` that sees every step (a replay's
    recording, :mod:`awesomedog_gym.experts.rerun_log`)."""
    from awesomedog_gym.metrics import run_episode
    from awesomedog_gym.train.policies import expert_config, make_env_and_policy

    course = CourseSpec.from_dict(job.course)
    config = expert_config(job.expert_config) if PolicySpec.parse(job.policy).kind == "expert" else None
    env, policy = make_env_and_policy(
        job.policy,
        job.env_id,
        {**job.env_kwargs, "track": course.track()},
        gait=job.gait,
        gait_fallback=job.gait_fallback,
        expert_config=config,
        max_steps=job.max_steps,
    )
    on_step = observe(env, policy) if observe is not None else None
    if job.fault is not None and job.fault.arm(job.index):
        steps = [0]

        def on_step(obs: Any, action: Any, info: dict[str, Any]) -> None:
            steps[0] += 1
            if steps[0] >= job.fault.after_steps:
                job.fault.trigger()

    try:
        result = run_episode(env, policy, seed=job.seed, on_step=on_step)
    finally:
        env.close()
    return {"job": job.index, "course": course.to_dict(), "episode": job.episode, **result.to_dict()}


def failure_message(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {exc}"


def _stderr(message: str) -> None:
    print(message, file=sys.stderr)


# ----------------------------------------------------------------------------- local processes
def default_workers() -> int:
    """The cores this process may run on."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


def _worker_loop(conn: Any) -> None:
    """A worker process: jobs in, ``("ok", record)`` or ``("error", message)`` out, until None or EOF."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's: it stops the workers itself
    while True:
        try:
            job = conn.recv()
        except (EOFError, OSError):
            return
        if job is None:
            return
        try:
            reply = ("ok", job_in_worker(job))
        except Exception as exc:
            reply = ("error", failure_message(exc))
        conn.send(reply)


@contextlib.contextmanager
def _thread_env() -> Iterator[None]:
    """``THREAD_ENV`` in this process's environment while workers start (a child copies it at start)."""
    saved = {k: os.environ.get(k) for k in THREAD_ENV}
    os.environ.update(THREAD_ENV)
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


class _Worker:
    def __init__(self, ctx: Any) -> None:
        self.conn, child = ctx.Pipe()
        with _thread_env():
            self.process = ctx.Process(target=_worker_loop, args=(child,), daemon=True)
            self.process.start()
        child.close()
        self.job: EvalJob | None = None

    def stop(self, timeout: float) -> None:
        with contextlib.suppress(OSError, BrokenPipeError):
            if self.job is None:
                self.conn.send(None)
        self.process.join(timeout if self.job is None else 0)
        if self.process.is_alive():
            self.process.kill()
            self.process.join(timeout)
        self.conn.close()


def _describe_exit(code: int | None) -> str:
    if code is not None and code < 0:
        with contextlib.suppress(ValueError):
            return f"killed by {signal.Signals(-code).name}"
    return f"exit code {code}"


def run_local(
    jobs: Iterable[EvalJob], workers: int | None = None, on_record: OnRecord | None = None, report: Report = _stderr
) -> list[dict[str, Any]]:
    """Run ``jobs`` in ``workers`` processes (default :func:`default_workers`); records sorted by job.

    A worker that dies holding a job is reported (``report``) and replaced; the job goes back to the
    front of the queue until it has had :data:`MAX_ATTEMPTS` tries, then gives an error record. If
    ``on_record`` raises (or Ctrl-C), the workers are stopped and the exception propagates: what
    ``on_record`` had kept is every finished record. Workers start with ``spawn`` (a fresh
    interpreter each), so a script that calls this needs the usual ``if __name__ == "__main__":``."""
    queue = deque(jobs)
    if workers is None:
        workers = default_workers()
    if isinstance(workers, bool) or workers < 1:
        raise ValueError(f"--workers must be >= 1, got {workers}")
    if not queue:
        return []
    ctx = mp.get_context("spawn")  # a fresh interpreter per worker: no forked threads, locks or GL contexts
    attempts: dict[int, int] = {}
    records: list[dict[str, Any]] = []
    pool: list[_Worker] = []

    def finish(record: dict[str, Any]) -> None:
        records.append(record)
        if on_record is not None:
            on_record(record)

    def failed(job: EvalJob, message: str) -> None:
        tries = attempts[job.index]
        again = tries < MAX_ATTEMPTS
        report(
            f"{job.label} (job {job.index}, attempt {tries} of {MAX_ATTEMPTS}): {message}"
            + ("; running it again" if again else "; recorded as an error")
        )
        if again:
            queue.appendleft(job)
        else:
            finish(error_record(job, message, tries))

    try:
        pool = [_Worker(ctx) for _ in range(min(workers, len(queue)))]
        while queue or any(w.job is not None for w in pool):
            for w in pool:
                if w.job is None and queue:
                    w.job = queue.popleft()
                    attempts[w.job.index] = attempts.get(w.job.index, 0) + 1
                    try:
                        w.conn.send(w.job)
                    except (OSError, BrokenPipeError):
                        pass  # it died idle: its sentinel says so below
            ready = set(wait([w.conn for w in pool if w.job is not None] + [w.process.sentinel for w in pool]))
            for k, w in enumerate(pool):
                reply = None
                if w.conn in ready or (w.process.sentinel in ready and w.job is not None and w.conn.poll()):
                    with contextlib.suppress(EOFError, OSError):
                        reply = w.conn.recv()
                if reply is not None:
                    job, w.job = w.job, None
                    if reply[0] == "ok":
                        finish(reply[1])
                    else:
                        failed(job, reply[1])
                elif w.process.sentinel in ready or (w.conn in ready and not w.process.is_alive()):
                    w.process.join()
                    job, code = w.job, w.process.exitcode
                    w.job = None
                    w.stop(0)
                    pool[k] = _Worker(ctx)
                    if job is not None:
                        failed(job, f"worker process {w.process.pid} died ({_describe_exit(code)})")
    finally:
        for w in pool:
            w.stop(timeout=5.0)
    return sorted(records, key=lambda r: r["job"])


# ----------------------------------------------------------------------------- Ray
def run_ray(
    jobs: Iterable[EvalJob], address: str | None = None, on_record: OnRecord | None = None, report: Report = _stderr
) -> list[dict[str, Any]]:
    """Run ``jobs`` as Ray tasks, one per job (1 CPU each); records sorted by job.

    Uses the Ray already initialised in this process if there is one; else connects to ``address``
    (``ray.init(address)``) or, without one, starts a local cluster, and shuts down what it started.
    Ray re-runs a task whose worker or node died, and one that raised, once (``max_retries=1``,
    ``retry_exceptions=True``; Ray's own log reports the re-run); a job that fails twice gives an
    error record. The nodes need this package installed (the same version): a task carries only its
    job, and the worker builds the course, env and policy."""
    import ray
    from ray.exceptions import RayError, RayTaskError

    jobs = list(jobs)
    if not jobs:
        return []
    started = not ray.is_initialized()
    if started:
        ray.init(address=address, include_dashboard=False, log_to_driver=False, logging_level="ERROR")
    task = ray.remote(job_in_worker).options(
        num_cpus=1, max_retries=MAX_ATTEMPTS - 1, retry_exceptions=True, runtime_env={"env_vars": dict(THREAD_ENV)}
    )
    pending = {task.remote(job): job for job in jobs}
    records: list[dict[str, Any]] = []
    try:
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            for ref in done:
                job = pending.pop(ref)
                try:
                    record = ray.get(ref)
                except RayTaskError as exc:  # raised in the task, every try
                    cause = exc.cause if isinstance(getattr(exc, "cause", None), BaseException) else exc
                    record = error_record(job, failure_message(cause), MAX_ATTEMPTS)
                except RayError as exc:  # the worker or its node died, every try
                    record = error_record(job, f"Ray task failed: {type(exc).__name__}", MAX_ATTEMPTS)
                if "error" in record:
                    report(f"{job.label} (job {job.index}) failed {MAX_ATTEMPTS} times: {record['error']}; recorded as an error")
                records.append(record)
                if on_record is not None:
                    on_record(record)
    finally:
        for ref in pending:
            with contextlib.suppress(Exception):
                ray.cancel(ref, force=True)
        if started:
            ray.shutdown()
    return sorted(records, key=lambda r: r["job"])
