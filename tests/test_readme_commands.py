"""benchmarks/readme_commands.py: every README command is found, and its SKIP and rewrite tables are
current. Running them all is the script's job (make readme-check, .ci/run); here only a tiny README."""

import importlib.util
import re
import shlex
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README_TEXT = (ROOT / "README.md").read_text()


def load_script(path: Path):
    """A benchmark script as a module, loaded from its file (benchmarks/ is not a package)."""
    spec = importlib.util.spec_from_file_location(f"benchmark_{path.stem}", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


rc = load_script(ROOT / "benchmarks" / "readme_commands.py")

FIXTURE = """# A tool

```bash
make run    # the main job
$ awesomedog train residual --seed 2 \\
    --out runs/x   # trains runs/x
awesomedog evaluate --expert-config '{"a": "#not a comment"}'

```

Text with `awesomedog compare expert
expert:gait=runs/x/model.zip --episodes 3` broken over two lines, a `--flag` and `awesomedog_gym/data`,
`MUJOCO_GL=egl awesomedog render --out d.png` and `.venv/bin/python -m pytest -q`.

| verb | example |
|---|---|
| `map` | `awesomedog map --out maps/` |

```python
import gymnasium as gym
```

```
Makefile   make run, make test
```

```python
print(1 + 1)  # 2
```

In Python: `gym.make("AwesomeDog/Walk-v0")`.
"""


@pytest.fixture(scope="module")
def steps():
    return rc.plan(rc.extract_commands(README_TEXT))


def test_the_extraction_reads_blocks_continuations_comments_table_cells_and_broken_spans():
    found = rc.extract_commands(FIXTURE)
    assert [(c.kind, c.text) for c in found] == [
        ("shell", "make run"),
        ("shell", "awesomedog train residual --seed 2 --out runs/x"),
        ("shell", """awesomedog evaluate --expert-config '{"a": "#not a comment"}'"""),
        ("shell", "awesomedog compare expert expert:gait=runs/x/model.zip --episodes 3"),
        ("shell", "MUJOCO_GL=egl awesomedog render --out d.png"),
        ("shell", ".venv/bin/python -m pytest -q"),
        ("shell", "awesomedog map --out maps/"),
        ("python", "import gymnasium as gym"),
        ("python", "print(1 + 1)  # 2"),
        ("python-call", 'gym.make("AwesomeDog/Walk-v0")'),
    ]
    lines = FIXTURE.splitlines()
    assert all(c.text.split()[0] in lines[c.line - 1] or c.kind == "python" for c in found)
    span = FIXTURE[found[1].start : found[1].end]
    assert found[1].line == 5 and span.startswith("$ awesomedog train") and span.endswith("--out runs/x   # trains runs/x")


def test_a_fenced_block_in_an_unknown_language_fails_the_extraction():
    with pytest.raises(rc.ExtractionError, match=r"line 3: a ```console block"):
        rc.extract_commands("text\n\n```console\n$ awesomedog drive\n```\n")


def test_every_awesomedog_command_word_in_the_readme_lies_inside_an_extracted_command():
    """An independent scan: each ``awesomedog <word>`` and each backticked ``make``/``pip``/``python`` of
    the README (outside unlabelled blocks, which hold no commands) is part of a command the script runs or skips."""
    commands = rc.extract_commands(README_TEXT)
    text_blocks = [(m.start(), m.end()) for m in re.finditer(r"^```[ \t]*\n.*?^```[ \t]*$", README_TEXT, re.M | re.S)]
    hits = [m.start() for m in re.finditer(r"(?<![\w/.-])awesomedog\s+[-a-zA-Z]", README_TEXT)]
    hits += [m.start() + 1 for m in re.finditer(r"(?<!`)`(?:make|pip|python3?)\s", README_TEXT)]
    outside = [h for h in hits if not any(a <= h < b for a, b in text_blocks)]
    missed = [README_TEXT[h : h + 60].split("\n")[0] for h in outside if not any(c.start <= h < c.end for c in commands)]
    assert len(outside) >= 20 and missed == []
    assert sum(c.kind == "python" for c in commands) == README_TEXT.count("```python\n")


def test_the_skip_and_rewrite_tables_name_commands_of_the_readme(steps):
    """plan() refuses stale entries; each SKIP entry and each rewrite is used by the README as it is."""
    assert {s.command.text for s in steps if s.skip} == set(rc.SKIP)
    used = {name for s in steps for name in s.rewrites}
    assert used == {r.name for r in rc.REWRITES}
    assert not any(s.skip and s.argv for s in steps)


def test_a_stale_skip_entry_or_rewrite_and_a_model_nobody_trains_are_refused():
    with pytest.raises(rc.ExtractionError) as err:
        rc.plan(rc.extract_commands(FIXTURE))
    message = str(err.value)
    assert "SKIP entry 'make test' is no command of README.md" in message
    assert "rewrite 'map_seconds'" not in message and "rewrite 'report_root' changes no command" in message
    reads_first = "`awesomedog evaluate --gait runs/y/model.zip` then `awesomedog train residual --out runs/y`"
    assert "reads runs/y/model.zip, which no command before it trains" in "; ".join(
        rc.missing_models([rc.Step(c, argv=["bash", "-c", c.text]) for c in rc.extract_commands(reads_first)])
    )


def test_every_rewritten_cli_command_is_accepted_by_the_cli_and_has_a_tiny_budget(steps):
    """What runs parses with the CLI's own parser (no command runs); training runs at most two PPO
    updates, laps and Walk-v0 episodes are capped, every episode count is one."""
    from awesomedog_gym.cli import build_parser

    parser = build_parser()
    checked = 0
    for s in steps:
        run = s.argv[-1] if s.argv and s.command.kind == "shell" else ""
        if not run.startswith("awesomedog ") or re.search(r"[;&|]|\bdo\b", run):
            continue
        words = shlex.split(run)[1:]
        if "--help" in words:
            continue
        try:
            args = parser.parse_args(words)
        except SystemExit:
            pytest.fail(f"the CLI refuses the rewritten README command {run!r}")
        checked += 1
        if args.verb == "train":
            assert args.timesteps is not None and args.timesteps <= 4096, run
        if args.verb in ("evaluate", "compare"):
            assert args.max_steps is not None and args.max_steps <= 100, run
            assert args.episodes == 1 or (args.verb == "compare" and args.suite and args.courses <= 2), (
                run
            )  # --suite: a lap a course
        if args.verb == "evaluate" and args.suite:
            assert args.course_index is not None or (args.courses or 100) <= 2, run
        if args.verb == "map":
            assert 0 < args.seconds <= 5, run
        if args.verb == "tune":
            assert args.max_steps is not None and args.max_steps <= 100 and args.courses <= 2, run
    assert checked >= 15


def test_commands_wait_for_the_ones_that_write_what_they_read():
    text = (
        "```bash\nawesomedog train residual --out runs/x\nawesomedog course --suite s --png c.png\n"
        "awesomedog evaluate --gait runs/x/model.zip --start-jitter 0.1\nawesomedog course --track t --png c.png\n"
        "awesomedog drive\n```\n"
    )
    found = rc.extract_commands(text)
    deps = rc.dependencies([rc.Step(c, argv=["bash", "-c", c.text]) for c in found])
    assert deps == {0: set(), 1: set(), 2: {0}, 3: {1}, 4: set()}


def test_the_runner_reports_failures_and_a_python_block_that_prints_what_the_readme_does_not_say(tmp_path, capsys):
    readme = tmp_path / "README.md"
    readme.write_text(
        "```bash\npython -c 'import sys; sys.exit(3)'\npython -c 'open(\"made.txt\", \"w\")'\n"
        'python -c \'print(open("made.txt").read() == "")\'\n```\n\n'
        "```python\nx = 2\n```\n\n```python\nprint(x * 2)  # 5\n```\n"
    )
    old_skip, old_rewrites = rc.SKIP, rc.REWRITES
    rc.SKIP, rc.REWRITES = {}, ()
    try:
        code = rc.main(["--readme", str(readme), "--quiet", "--jobs", "1"])
    finally:
        rc.SKIP, rc.REWRITES = old_skip, old_rewrites
    out = capsys.readouterr().out
    assert code == 1
    rows = [r for r in out.splitlines() if r.startswith("| ") and r[2].isdigit()]
    assert [r.split(" | ")[4] for r in rows] == ["3", "0", "0", "0", "1"]
    assert "printed '4', the README says '5'" in out and "5 commands run" in out and "2 failed" in out


@pytest.mark.parametrize(
    "line, command",
    [
        ("awesomedog drive   # the start", "awesomedog drive"),
        ("""awesomedog evaluate --expert-config '{"x": "#1"}' # c""", """awesomedog evaluate --expert-config '{"x": "#1"}'"""),
        ('echo "a \\" # still quoted" # c', 'echo "a \\" # still quoted"'),
        ("echo issue#23", "echo issue#23"),
    ],
)
def test_a_shell_comment_starts_at_a_hash_that_begins_a_word_outside_quotes(line, command):
    assert rc._strip_comment(line) == command
