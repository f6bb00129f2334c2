"""The user's README and the experiment notes: short, linked, one note per study with its four parts."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
EXPERIMENTS = ROOT / "docs" / "experiments"
LINK = re.compile(r"\]\(([^)#\s]+)(?:#[^)]*)?\)")


def _markdown_files() -> list[Path]:
    return [ROOT / "README.md", *sorted(EXPERIMENTS.rglob("*.md"))]


def test_the_readme_is_a_users_readme_of_at_most_250_lines():
    lines = (ROOT / "README.md").read_text().splitlines()
    assert len(lines) <= 250, f"README.md has {len(lines)} lines; experiment logs belong in docs/experiments/"


def test_every_relative_link_in_the_docs_resolves():
    broken = []
    for md in _markdown_files():
        for target in LINK.findall(md.read_text()):
            if "://" not in target and not (md.parent / target).exists():
                broken.append(f"{md.relative_to(ROOT)} -> {target}")
    assert broken == []


def test_each_study_has_a_note_in_four_parts_and_is_listed_in_the_index():
    index = (EXPERIMENTS / "README.md").read_text()
    studies = sorted(p for p in EXPERIMENTS.iterdir() if p.is_dir())
    assert len(studies) >= 6
    for study in studies:
        note = (study / "README.md").read_text()
        for part in ("**Question.**", "**Setup.**", "## Result", "## Conclusion"):
            assert part in note, f"{study.name}/README.md lacks {part}"
        assert f"]({study.name}/)" in index, f"docs/experiments/README.md does not list {study.name}"
