"""Regenerate the generated tables of the README, docs/agents.md and docs/courses.md from the result JSONs under docs/experiments/.

    .venv/bin/python benchmarks/report.py            # print every registered table
    .venv/bin/python benchmarks/report.py --check    # exit 1 naming each table that differs
    .venv/bin/python benchmarks/report.py --write    # rewrite them in place

A table sits in the markdown between ``<!-- table:NAME -->`` and ``<!-- /table:NAME -->``;
the tables are registered in :data:`awesomedog_gym.report.TABLES`. Bad input (a missing JSON,
an unclosed marker, an unknown table) gets one line on stderr and exit code 2.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from awesomedog_gym.report import TABLES, ReportError, default_root, render, rewrite, stale_tables

#: The markdown files holding generated tables, relative to the checkout.
DEFAULT_FILES = ("README.md", "docs/agents.md", "docs/courses.md")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    mode = ap.add_mutually_exclusive_group()
    mode.add_argument("--check", action="store_true", help="exit 1 if a generated table in the files differs from the JSONs")
    mode.add_argument("--write", action="store_true", help="rewrite the generated tables in the files in place")
    ap.add_argument(
        "files",
        nargs="*",
        type=Path,
        help="markdown files holding tables (default: the checkout's README.md, docs/agents.md and docs/courses.md)",
    )
    ap.add_argument("--root", type=Path, default=None, help="the checkout holding docs/experiments (default: this package's)")
    args = ap.parse_args(argv)
    root = args.root or default_root()
    files = args.files or [root / name for name in DEFAULT_FILES]
    try:
        if not (args.check or args.write):
            for name in TABLES:
                print(f"<!-- table:{name} -->\n{render(name, root)}<!-- /table:{name} -->\n")
            return 0
        stale = False
        for path in files:
            try:
                text = path.read_text()
            except OSError as exc:
                raise ReportError(f"cannot read {path}: {exc.strerror}") from None
            if args.check:
                for name in stale_tables(text, root, str(path)):
                    print(
                        f"{path}: table {name!r} differs from its JSONs (benchmarks/report.py --write rewrites it)",
                        file=sys.stderr,
                    )
                    stale = True
            else:
                new, changed = rewrite(text, root, str(path))
                if changed:
                    tmp = path.with_name(path.name + ".tmp")
                    tmp.write_text(new)
                    tmp.replace(path)
                print(f"{path}: rewrote {', '.join(changed)}" if changed else f"{path}: up to date")
        return 1 if stale else 0
    except ReportError as exc:
        print(f"report: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
