"""Run every command of README.md on a fresh copy of the checkout, with tiny budgets.

    .venv/bin/python benchmarks/readme_commands.py              # run them all (make readme-check; .ci/run)
    .venv/bin/python benchmarks/readme_commands.py --list       # each command and how it would run; runs nothing
    .venv/bin/python benchmarks/readme_commands.py --only map course   # the commands containing these words
    .venv/bin/python benchmarks/readme_commands.py --keep       # keep (and name) the scratch copy

**What a command is** (:func:`extract_commands`): each line of a fenced ``bash``/``sh``/``shell``
block (``\\`` continuations joined, ``#`` comments cut, a leading ``$ `` prompt dropped); each
``python`` block (block k runs after blocks 1..k-1 in one interpreter, as a reader pastes them);
and every inline code span outside fenced blocks that starts with one of :data:`COMMAND_WORDS`
(the CLI table's examples, the results' commands, a span broken over two lines joined) or is a
``gym.make(...)`` call (run after ``import gymnasium as gym; import awesomedog_gym``, then reset
once). A fenced block in a language not in :data:`FENCES` fails the extraction, so a new
``console`` block is not quietly left out; unlabelled blocks (the layout tree) hold no commands.

**How each runs** (:func:`plan`): a command in :data:`SKIP` is listed with its reason and not
run; every other one runs after the :data:`REWRITES` (regular expressions, applied in order,
each with its reason) made its budget tiny. A python block whose last line is ``print(...)  #
TEXT`` must print TEXT as its last line of output. The commands run through ``bash -e -o pipefail
-c`` in one scratch copy of the checkout's files (``git ls-files``: tracked and untracked-but-not-ignored
files as they are on disk, modification times kept; ``.venv`` a link to this interpreter's
environment) with its ``bin/`` first on ``PATH`` and ``VENV`` naming it; ``--jobs`` (default: the usable cores) at a time, in
README order, each after the earlier commands that write a path it names or name a path it writes
(:func:`dependencies`), so the one that reads the model an earlier one trained
(``runs/res_T2/model.zip``) finds it. A command that appears twice runs once.

Stale tables fail: a SKIP entry that is no README command, a rewrite that changes no command, or a
model path no earlier command writes is an extraction error (exit 2, also checked by
``tests/test_readme_commands.py`` without running anything). A command that exceeds
:data:`TIMEOUT_S` fails: give it a rewrite. Prints one row per command (README form, the form run,
exit code, wall seconds, CPU seconds) and exits 1 when any command failed.
"""

from __future__ import annotations

import argparse
import concurrent.futures
import os
import re
import shlex
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
#: Per command, seconds: the slowest (the training run with its final evaluation) takes 25 CPU
#: seconds, 70 s of wall time on 2 busy cores; a command far beyond that has a full budget (or
#: serves until Ctrl-C) and needs a rewrite or a SKIP entry.
TIMEOUT_S = 150
#: The first word of an inline code span that makes it a command.
COMMAND_WORDS = ("awesomedog", "make", "python", "python3", "pip")
#: Fence languages: shell lines, a python session, or text that holds no commands.
FENCES = {
    "bash": "shell",
    "sh": "shell",
    "shell": "shell",
    "python": "python",
    "py": "python",
    "": "text",
    "text": "text",
    "json": "text",
}
#: An inline python call that builds an env.
_GYM_CALL = re.compile(r"^gym\.make\(.*\)$", re.S)
_FENCE = re.compile(
    r"^(?P<indent> {0,3})(?P<fence>```+|~~~+)[ \t]*(?P<lang>[\w+-]*)[^\n]*\n(?P<body>.*?)^(?P=indent)(?P=fence)[ \t]*$",
    re.M | re.S,
)
_SPAN = re.compile(r"(?<!`)`(?!`)(?P<code>[^`]+?)`(?!`)")
_MODEL = re.compile(r"\bruns/(?P<run>[\w.-]+)/model\.zip\b")
#: Options whose value is a file or folder the command writes.
OUTPUT_FLAGS = ("--out", "--json", "--png", "--plot", "--video", "--resume", "--write-config")
_RUN_OUT = re.compile(r"--out[ =]runs/(?P<run>[\w.-]+)/?(?:\s|$)")


class ExtractionError(ValueError):
    """The README or the tables here are out of step (exit code 2)."""


@dataclass(frozen=True)
class Command:
    """One command of the README. ``kind``: ``shell``, ``python`` (a fenced block; ``text`` is its
    source) or ``python-call`` (an inline ``gym.make(...)``); ``start``/``end``: character offsets
    of its source in the README; ``line``: the 1-based line it starts on."""

    kind: str
    text: str
    line: int
    start: int
    end: int

    @property
    def label(self) -> str:
        if self.kind == "python":
            return f"python block at line {self.line}"
        return self.text


@dataclass(frozen=True)
class Rewrite:
    """``pattern`` (a regular expression, searched) replaced by ``replacement`` in every shell command
    it matches; ``why`` says why the smaller budget still runs what the README shows."""

    name: str
    pattern: str
    replacement: str
    why: str

    def apply(self, command: str) -> str:
        return re.sub(self.pattern, self.replacement, command)


def _cli_verbs() -> tuple[str, ...]:
    """The ``awesomedog`` verbs, from the CLI's own parser."""
    from awesomedog_gym.cli import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return tuple(sub.choices)


#: Commands not run here, with the reason (the README text, whitespace collapsed).
SKIP: dict[str, str] = {
    "make test": "the test suite itself: .ci/run runs it just before this check",
    "make bench": "the benchmarks time throughput for minutes; tests/test_benchmarks.py checks that they import and run",
    'pip install -c constraints.txt torch==2.13.0 && pip install -c constraints.txt -e ".[train,octomap,video,dev]"': "installs into the environment this check runs in (minutes, the network); `make setup` installs the same "
    "packages from constraints.txt and is how this environment was made",
    "pip install .": "installs into the environment this check runs in (see the line above); `make setup` covers it",
    "awesomedog compare --suite test-easy --courses 100 --workers 2 expert ppo-scan bc-depth dagger-depth dagger-depth-medium": "the "
    "leaderboard: 500 laps, about 12 minutes on 2 cores; tests/test_leaderboard.py runs the same verb with --suite on 2 "
    "courses, and the shipped agents load there",
    "make lock": "upgrades the pins: installs the newest allowed releases in a scratch venv (minutes, the network) and "
    "rewrites constraints.txt; tests/test_pins.py checks the pins it writes",
}

#: Budget rewrites, applied in this order to every shell command that is run.
REWRITES: tuple[Rewrite, ...] = (
    Rewrite(
        "verb_placeholder",
        r"^awesomedog VERB --help$",
        "for verb in " + " ".join(_cli_verbs()) + '; do awesomedog "$verb" --help > /dev/null; done',
        "`VERB` stands for each verb of the CLI's parser",
    ),
    Rewrite(
        "make_this_venv",
        r"^make (?P<targets>[\w-]+( [\w-]+)*)$",
        r'make -o "$VENV/.installed-stamp" \g<targets>',
        "the Makefile's VENV is this check's environment (exported as VENV) and its install is not redone: a fresh "
        "clone's own `make setup` installs for minutes; `make run`'s lap runs whole (about 10 s)",
    ),
    Rewrite(
        "train_timesteps",
        r"--timesteps \d+",
        "--timesteps 2048",
        "2,048 env steps: one PPO update of the packaged recipe (32 envs x 64 steps)",
    ),
    Rewrite(
        "train_minutes",
        r"--max-minutes \d+(\.\d+)?",
        "--timesteps 2048 --max-minutes 1",
        "a 30-minute run cut to one PPO update (2,048 env steps)",
    ),
    Rewrite(
        "train_final_eval_once",
        r"^(awesomedog train (?!.*--out runs/try\b).*)$",
        r"\1 --no-eval",
        "the final evaluation against the scripted gait (40 Walk-v0 episodes of 1,000 steps, about 20 s) runs once, "
        "in the quick start's 'same pipeline' run (runs/try)",
    ),
    Rewrite("episodes", r"--episodes \d+", "--episodes 1", "one episode per policy"),
    Rewrite("courses", r"--courses \d+", "--courses 2", "two courses of each suite (still two workers)"),
    Rewrite(
        "lap_steps",
        r"^(awesomedog (?:evaluate|compare|tune) (?!.*--max-steps).*)$",
        r"\1 --max-steps 100",
        "each episode capped at 100 control steps (2 s of sim time; a lap is about 50 s, a Walk-v0 episode 20 s)",
    ),
    Rewrite(
        "map_seconds",
        r"^(awesomedog map\b(?!.*--seconds).*)$",
        r"\1 --seconds 2",
        "the maps of the first 2 s of the lap, not the whole lap",
    ),
    Rewrite(
        "report_root",
        r"^(python3? benchmarks/report\.py --write)$",
        r"\1 --root .",
        "the tables of this scratch copy: without --root the script rewrites the README of the checkout the "
        "package is installed from",
    ),
)


# ----------------------------------------------------------------------------- extraction
def _line_of(text: str, offset: int) -> int:
    return text.count("\n", 0, offset) + 1


def _strip_comment(line: str) -> str:
    """``line`` without a shell comment (a ``#`` at the start of a word, outside quotes)."""
    quote, i = None, 0
    while i < len(line):
        ch = line[i]
        if ch == "\\" and quote != "'":
            i += 2  # an escaped character (outside single quotes) ends nothing
            continue
        if quote:
            quote = None if ch == quote else quote
        elif ch in "'\"":
            quote = ch
        elif ch == "#" and (i == 0 or line[i - 1].isspace()):
            return line[:i].rstrip()
        i += 1
    return line.rstrip()


def _shell_commands(body: str, body_start: int, text: str) -> list[Command]:
    commands = []
    pending, pending_start = "", None
    offset = body_start
    for raw in body.splitlines(keepends=True):
        line_start, offset = offset, offset + len(raw)
        line = raw.rstrip("\n")
        if pending_start is None:
            stripped = line.lstrip()
            if stripped.startswith("$ "):
                stripped = stripped[2:]
            line = stripped
            pending_start = line_start
        cut = _strip_comment(line)
        if cut.endswith("\\"):
            pending += cut[:-1] + " "
            continue
        command = " ".join((pending + cut).split())
        if command:
            commands.append(Command("shell", command, _line_of(text, pending_start), pending_start, line_start + len(line)))
        pending, pending_start = "", None
    if pending_start is not None:
        raise ExtractionError(
            f"README.md line {_line_of(text, pending_start)}: a `\\` continuation runs off the end of its block"
        )
    return commands


def _command_word(code: str) -> str:
    """The program a shell line starts (``VAR=value`` assignments passed, ``.venv/bin/`` dropped)."""
    words = [w for w in code.split(" ") if not re.match(r"^[A-Za-z_]\w*=", w)]
    return words[0].rsplit("/", 1)[-1] if words else ""


def extract_commands(text: str) -> list[Command]:
    """The commands of a README's ``text`` in document order (see the module docstring)."""
    found: list[Command] = []
    fenced: list[tuple[int, int]] = []
    for m in _FENCE.finditer(text):
        fenced.append((m.start(), m.end()))
        lang = m["lang"].lower()
        if lang not in FENCES:
            raise ExtractionError(
                f"README.md line {_line_of(text, m.start())}: a ```{lang} block: unknown language "
                f"(benchmarks/readme_commands.py knows {', '.join(sorted(k for k in FENCES if k))})"
            )
        if FENCES[lang] == "shell":
            found += _shell_commands(m["body"], m.start("body"), text)
        elif FENCES[lang] == "python":
            found.append(
                Command("python", m["body"].rstrip("\n"), _line_of(text, m.start("body")), m.start("body"), m.end("body"))
            )
    for m in _SPAN.finditer(text):
        if any(a <= m.start() < b for a, b in fenced):
            continue
        code = " ".join(m["code"].split())
        if _command_word(code) in COMMAND_WORDS:
            found.append(Command("shell", code, _line_of(text, m.start()), m.start("code"), m.end("code")))
        elif _GYM_CALL.match(code):
            found.append(Command("python-call", code, _line_of(text, m.start()), m.start("code"), m.end("code")))
    return sorted(found, key=lambda c: c.start)


# ----------------------------------------------------------------------------- plan
@dataclass
class Step:
    """How one README command runs: ``skip`` (the reason) or ``argv`` (what runs) and ``shown`` (the
    rewritten form as printed, "" when it runs as written); ``same_as``: the index of an earlier step
    that runs the same thing; ``expect``: the last line a python block must print."""

    command: Command
    shown: str = ""
    argv: list[str] = field(default_factory=list)
    skip: str = ""
    rewrites: tuple[str, ...] = ()
    same_as: int | None = None
    expect: str | None = None


def _python_session(blocks: list[Command]) -> str:
    return "\n\n".join(b.text for b in blocks)


def _expected_output(block: str) -> str | None:
    last = block.strip().splitlines()[-1]
    m = re.match(r"^print\(.*\)\s+#\s*(?P<expect>.+)$", last)
    return m["expect"].strip() if m else None


def plan(commands: list[Command]) -> list[Step]:
    """One :class:`Step` per command; raises :class:`ExtractionError` for stale tables (a SKIP entry
    or a rewrite that no command uses) or a model path that no earlier command trains."""
    steps: list[Step] = []
    used: set[str] = set()
    skipped: set[str] = set()
    blocks: list[Command] = []
    seen: dict[str, int] = {}
    for c in commands:
        step = Step(c)
        if c.kind == "python":
            blocks.append(c)
            step.argv = [sys.executable, "-c", _python_session(blocks)]
            step.shown = "" if len(blocks) == 1 else f"after the {len(blocks) - 1} python block(s) above"
            step.expect = _expected_output(c.text)
        elif c.kind == "python-call":
            source = f"import gymnasium as gym\nimport awesomedog_gym\nenv = {c.text}\nenv.reset(seed=0)\nenv.close()"
            step.argv = [sys.executable, "-c", source]
            step.shown = f"env = {c.text}; env.reset(seed=0)"
        elif c.text in SKIP:
            step.skip = SKIP[c.text]
            skipped.add(c.text)
        else:
            run = c.text
            for r in REWRITES:
                new = r.apply(run)
                if new != run:
                    used.add(r.name)
                    step.rewrites += (r.name,)
                run = new
            step.shown = "" if run == c.text else run
            step.argv = ["bash", "-e", "-o", "pipefail", "-c", run]
        key = "\0".join(step.argv)
        if step.argv and key in seen:
            step.same_as = seen[key]
        elif step.argv:
            seen[key] = len(steps)
        steps.append(step)
    problems = [f"SKIP entry {k!r} is no command of README.md" for k in SKIP if k not in skipped]
    problems += [f"rewrite {r.name!r} changes no command of README.md" for r in REWRITES if r.name not in used]
    problems += missing_models(steps)
    if problems:
        raise ExtractionError("; ".join(problems))
    return steps


def missing_models(steps: list[Step]) -> list[str]:
    """Each ``runs/NAME/model.zip`` a run command reads before any earlier command wrote ``--out runs/NAME``."""
    trained: set[str] = set()
    problems = []
    for s in steps:
        if not s.argv:
            continue
        run = s.argv[-1]
        for m in _MODEL.finditer(run):
            if m["run"] not in trained:
                problems.append(
                    f"README.md line {s.command.line}: {s.command.label!r} reads runs/{m['run']}/model.zip, "
                    "which no command before it trains (--out runs/" + m["run"] + ")"
                )
        trained.update(m["run"] for m in _RUN_OUT.finditer(run + " "))
    return problems


# ----------------------------------------------------------------------------- running
def _words(run: str) -> list[str]:
    try:
        return shlex.split(run)
    except ValueError:
        return run.split()


def _path_words(run: str) -> set[str]:
    """The words of a shell command that look like paths (a ``/``, or a file extension), values of
    ``--flag=VALUE`` and ``expert:gait=PATH`` included."""
    words = [w.rsplit("=", 1)[1] if "=" in w and (w.startswith("--") or ":" in w) else w for w in _words(run)]
    return {w.rstrip("/") for w in words if not w.startswith("-") and ("/" in w or re.search(r"\.[A-Za-z]\w*$", w))}


def _written_paths(run: str) -> set[str]:
    """The values of a shell command's output options (:data:`OUTPUT_FLAGS`)."""
    words = _words(run)
    return {b.rstrip("/") for a, b in zip(words, words[1:]) if a in OUTPUT_FLAGS}


def _overlap(a: set[str], b: set[str]) -> bool:
    """Some path of ``a`` equals one of ``b`` or lies inside it (or the reverse)."""
    return any(x == y or x.startswith(y + "/") or y.startswith(x + "/") for x in a for y in b)


def dependencies(steps: list[Step]) -> dict[int, set[int]]:
    """For each step that runs, the earlier steps it waits for (with ``--jobs`` > 1): those that write
    a path it names (``--out runs/res_T2`` before ``runs/res_T2/model.zip``), or name a path it writes.
    Python steps name no paths."""
    names, writes = {}, {}
    for i, s in enumerate(steps):
        if s.argv and s.same_as is None:
            shell = s.command.kind == "shell"
            names[i] = _path_words(s.argv[-1]) if shell else set()
            writes[i] = _written_paths(s.argv[-1]) if shell else set()
    return {j: {i for i in names if i < j and (_overlap(names[j], writes[i]) or _overlap(writes[j], names[i]))} for j in names}


def scratch_copy(dest: Path) -> int:
    """Copy the checkout's files (tracked, and untracked but not ignored) into ``dest``; returns how many."""
    try:
        listed = subprocess.run(
            ["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
            cwd=ROOT,
            capture_output=True,
            text=True,
            check=True,
        ).stdout
    except (OSError, subprocess.CalledProcessError) as exc:
        raise ExtractionError(f"cannot list the checkout's files with git ls-files: {exc}") from None
    n = 0
    for rel in filter(None, listed.split("\0")):
        src = ROOT / rel
        if src.is_file():  # a tracked file deleted in the work tree is not copied
            target = dest / rel
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, target)
            n += 1
    return n


def child_env() -> dict[str, str]:
    env = dict(os.environ)
    env["PATH"] = str(Path(sys.executable).parent) + os.pathsep + env.get("PATH", "")
    env["VENV"] = sys.prefix
    env.setdefault("MUJOCO_GL", "egl")
    env.setdefault("MPLBACKEND", "Agg")
    return env


@dataclass
class Outcome:
    """``rc`` None: not run. ``seconds``: wall time; ``cpu_seconds``: user + system time of the
    command and every process it waited for (a measure that other load on the machine leaves alone)."""

    rc: int | None = None
    seconds: float = 0.0
    cpu_seconds: float = 0.0
    output: str = ""
    note: str = ""


def run_step(step: Step, cwd: Path, env: dict[str, str], timeout_s: float = TIMEOUT_S) -> Outcome:
    """Run one step in ``cwd`` (its own process group, killed whole past ``timeout_s``)."""
    with tempfile.TemporaryFile(mode="w+") as log:
        t0 = time.perf_counter()
        proc = subprocess.Popen(
            step.argv, cwd=cwd, env=env, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, start_new_session=True
        )
        timed_out = threading.Event()

        def kill() -> None:
            timed_out.set()
            try:
                os.killpg(proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass

        timer = threading.Timer(timeout_s, kill)
        timer.start()
        try:
            _, status, usage = os.wait4(proc.pid, 0)
        finally:
            timer.cancel()
        proc.returncode = os.waitstatus_to_exitcode(status)
        seconds = time.perf_counter() - t0
        log.seek(0)
        output = log.read()
    outcome = Outcome(proc.returncode, seconds, usage.ru_utime + usage.ru_stime, output)
    if timed_out.is_set():
        outcome.rc, outcome.note = 124, f"ran past {timeout_s:.0f} s: give it a budget rewrite"
    elif outcome.rc == 0 and step.expect is not None:
        lines = output.strip().splitlines()
        last = lines[-1].strip() if lines else ""
        if last != step.expect:
            outcome.rc, outcome.note = 1, f"printed {last!r}, the README says {step.expect!r}"
    return outcome


def run_all(steps: list[Step], cwd: Path, jobs: int, on_done: Any = None) -> list[Outcome]:
    """Run the steps in README order, ``jobs`` at a time, each after the steps it depends on."""
    env = child_env()
    outcomes = [Outcome() for _ in steps]
    deps = dependencies(steps)
    pending = [i for i in sorted(deps)]
    finished: set[int] = set()
    with concurrent.futures.ThreadPoolExecutor(max_workers=jobs) as pool:
        running: dict[concurrent.futures.Future, int] = {}
        while pending or running:
            for i in [i for i in pending if deps[i] <= finished][: jobs - len(running)]:
                pending.remove(i)
                running[pool.submit(run_step, steps[i], cwd, env)] = i
            done, _ = concurrent.futures.wait(running, return_when=concurrent.futures.FIRST_COMPLETED)
            for future in done:
                i = running.pop(future)
                outcomes[i] = future.result()
                finished.add(i)
                if on_done is not None:
                    on_done(steps[i], outcomes[i])
    for i, s in enumerate(steps):
        if s.same_as is not None:
            outcomes[i] = Outcome(outcomes[s.same_as].rc)
    return outcomes


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def table(steps: list[Step], outcomes: list[Outcome]) -> str:
    rows = ["| # | line | README command | run as | rc | s | cpu s |", "|---:|---:|---|---|---:|---:|---:|"]
    for i, (s, o) in enumerate(zip(steps, outcomes), 1):
        if s.skip:
            run_as = f"SKIP: {s.skip}"
        elif s.same_as is not None:
            run_as = f"same as #{s.same_as + 1}"
        else:
            run_as = s.shown or "as is"
        ran = o.rc is not None and s.same_as is None
        rc = "-" if o.rc is None else str(o.rc)
        seconds, cpu = (f"{o.seconds:.1f}", f"{o.cpu_seconds:.1f}") if ran else ("-", "-")
        rows.append(f"| {i} | {s.command.line} | `{_cell(s.command.label)}` | {_cell(run_as)} | {rc} | {seconds} | {cpu} |")
    return "\n".join(rows)


def rewrites_legend(steps: list[Step]) -> str:
    """Each rewrite with its reason and the rows (of :func:`table`) it changed."""
    lines = ["rewrites (in the order applied):"]
    for r in REWRITES:
        rows = [str(i) for i, s in enumerate(steps, 1) if r.name in s.rewrites]
        lines.append(f"  {r.name} (#{', #'.join(rows) if rows else ' none'}): /{r.pattern}/ -> {r.replacement!r}; {r.why}")
    return "\n".join(lines)


def select(steps: list[Step], words: list[str]) -> list[Step]:
    """The steps whose README text contains one of ``words``, and the earlier ones they depend on."""
    deps = dependencies(steps)
    wanted = {i for i, s in enumerate(steps) if any(w in s.command.text for w in words)}
    stack = list(wanted)
    while stack:
        for j in deps.get(stack.pop(), set()) - wanted:
            wanted.add(j)
            stack.append(j)
    chosen = [s for i, s in enumerate(steps) if i in wanted]
    for s in chosen:
        s.same_as = None
    return chosen


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--list", action="store_true", help="print each command and how it would run; run nothing")
    ap.add_argument(
        "--only",
        nargs="+",
        default=None,
        metavar="WORD",
        help="only the commands whose README text contains one of these words (and those they depend on)",
    )
    ap.add_argument(
        "--jobs",
        type=int,
        default=len(os.sched_getaffinity(0)),
        help="commands run at a time (default: the usable cores); a command waits for the earlier ones that name a path it names",
    )
    ap.add_argument("--keep", action="store_true", help="keep the scratch copy (its path is printed)")
    ap.add_argument("--readme", type=Path, default=README, help="the README to read (default: the checkout's)")
    ap.add_argument("--quiet", action="store_true", help="no progress bar")
    ap.add_argument(
        "--output", action="store_true", help="print every command's output after the table (else only the failures')"
    )
    args = ap.parse_args(argv)
    if args.jobs < 1:
        ap.error(f"--jobs must be >= 1, got {args.jobs}")
    try:
        steps = plan(extract_commands(args.readme.read_text()))
    except (ExtractionError, OSError) as exc:
        print(f"readme_commands: {exc}", file=sys.stderr)
        return 2
    if args.only:
        steps = select(steps, args.only)
    if args.list:
        print(table(steps, [Outcome() for _ in steps]))
        print("\n" + rewrites_legend(steps))
        return 0
    from tqdm import tqdm

    scratch = Path(tempfile.mkdtemp(prefix="readme_commands_"))
    t_start = time.perf_counter()
    try:
        try:
            n = scratch_copy(scratch)
        except ExtractionError as exc:
            print(f"readme_commands: {exc}", file=sys.stderr)
            return 2
        (scratch / ".venv").symlink_to(sys.prefix, target_is_directory=True)  # `.venv/bin/awesomedog` works there too
        print(
            f"running the README's commands in a copy of the checkout ({n} files, {args.jobs} at a time): {scratch}",
            file=sys.stderr,
        )
        bar = tqdm(
            total=sum(bool(s.argv) and s.same_as is None for s in steps),
            desc="README commands",
            file=sys.stderr,
            disable=args.quiet or not sys.stderr.isatty(),
            leave=False,
        )

        def report(step: Step, o: Outcome) -> None:
            bar.update()
            bar.write(f"rc {o.rc:>3} {o.seconds:6.1f} s  {step.command.label}", file=sys.stderr)

        outcomes = run_all(steps, scratch, args.jobs, report)
        bar.close()
    finally:
        if args.keep:
            print(f"kept {scratch}", file=sys.stderr)
        else:
            shutil.rmtree(scratch, ignore_errors=True)
    total = time.perf_counter() - t_start
    print(table(steps, outcomes))
    print("\n" + rewrites_legend(steps))
    ran = [o for s, o in zip(steps, outcomes) if o.rc is not None and s.same_as is None]
    failed = [(s, o) for s, o in zip(steps, outcomes) if o.rc not in (None, 0) and s.same_as is None]
    skipped = sum(bool(s.skip) for s in steps)
    print(
        f"\n{len(ran)} commands run ({args.jobs} at a time), {skipped} skipped, "
        f"{sum(s.same_as is not None for s in steps)} duplicates; {len(failed)} failed; "
        f"{total:.1f} s in all, {sum(o.cpu_seconds for o in ran):.1f} CPU s"
    )
    if args.output:
        for s, o in zip(steps, outcomes):
            if o.rc is not None and s.same_as is None:
                print(f"\n--- rc {o.rc}, README.md line {s.command.line}: {s.command.label}\n{o.output.rstrip()}")
    for s, o in failed:
        print(f"\n--- FAILED (rc {o.rc}) README.md line {s.command.line}: {s.command.label}")
        if s.shown:
            print(f"    run as: {s.shown}")
        if o.note:
            print(f"    {o.note}")
        print("\n".join(o.output.strip().splitlines()[-25:]))
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
