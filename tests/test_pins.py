"""Pinned versions: the stored headline results, constraints.txt, pyproject.toml and the installed
MuJoCo agree, so a table measured on another MuJoCo is noticed, not trusted.

The laps differ between MuJoCo releases (the expert's jittered laps on seeds 100-109: 48.84 s
mean on 4.0.0 and 4.0.1, 49.06 s on 4.1.0), so a result reproduces only on the MuJoCo it
records in ``meta.provenance.versions.mujoco``.
"""

import importlib.metadata as md
import re
from pathlib import Path

import pytest
import tomllib
from packaging.requirements import Requirement
from packaging.specifiers import SpecifierSet
from packaging.utils import canonicalize_name

from awesomedog_gym.metrics import read_json

ROOT = Path(__file__).resolve().parents[1]
CONSTRAINTS = ROOT / "constraints.txt"
HEADLINE_LIST = ROOT / "docs" / "experiments" / "headline_results.txt"


def read_pins(path: Path = CONSTRAINTS) -> dict[str, str]:
    """``{canonical name: version}`` of a constraints file; every entry must be an exact ``==`` pin."""
    pins: dict[str, str] = {}
    for number, line in enumerate(path.read_text().splitlines(), 1):
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        req = Requirement(line)
        specs = list(req.specifier)
        assert len(specs) == 1 and specs[0].operator == "==" and not req.marker, (
            f"{path.name}:{number}: {line!r} is not an exact pin (name==version)"
        )
        name = canonicalize_name(req.name)
        assert name not in pins, f"{path.name}:{number}: {req.name} is pinned twice"
        pins[name] = specs[0].version
    return pins


def headline_paths() -> list[Path]:
    """The JSONs listed in docs/experiments/headline_results.txt (comments and blank lines aside)."""
    lines = [line.split("#", 1)[0].strip() for line in HEADLINE_LIST.read_text().splitlines()]
    return [ROOT / line for line in lines if line]


def recorded_mujoco() -> dict[str, str]:
    """``{path: MuJoCo version}`` of each headline JSON that records one (older JSONs do not)."""
    out = {}
    for path in headline_paths():
        meta, _ = read_json(path)
        version = meta.get("provenance", {}).get("versions", {}).get("mujoco")
        if version is not None:
            out[str(path.relative_to(ROOT))] = version
    return out


def base_version(version: str) -> str:
    """``2.13.0+cpu`` -> ``2.13.0``: a local build label is not another release."""
    return version.split("+", 1)[0]


def test_the_headline_list_names_lap_jsons_and_one_records_its_mujoco():
    paths = headline_paths()
    assert paths, f"{HEADLINE_LIST} lists no JSON"
    for path in paths:
        assert path.is_file(), f"{HEADLINE_LIST.name} lists {path.relative_to(ROOT)}, which does not exist"
        assert read_json(path) is not None, f"{path.relative_to(ROOT)} holds no laps"
    assert recorded_mujoco(), "no headline JSON records meta.provenance.versions.mujoco: nothing to compare"


def test_the_installed_mujoco_is_the_one_the_headline_results_were_made_with():
    installed = md.version("mujoco")
    stale = {path: v for path, v in recorded_mujoco().items() if v != installed}
    assert not stale, (
        f"MuJoCo {installed} is installed; these results were measured on another and are not known to "
        f"reproduce on it: {stale}. Install the pinned versions (make setup) or re-measure them "
        "(docs/ecosystem.md, 'Pinned versions')."
    )


def test_constraints_pin_the_mujoco_the_headline_results_were_made_with():
    pinned = read_pins()["mujoco"]
    stale = {path: v for path, v in recorded_mujoco().items() if v != pinned}
    assert not stale, f"constraints.txt pins MuJoCo {pinned}, these results were measured on another: {stale}"


def declared_requirements() -> list[Requirement]:
    """pyproject.toml's dependencies and every optional extra's."""
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    lines = list(project["dependencies"]) + [r for extra in project["optional-dependencies"].values() for r in extra]
    return [Requirement(line) for line in lines]


def test_every_pin_is_a_declared_dependency_within_its_range():
    pins = read_pins()
    declared: dict[str, SpecifierSet] = {}
    extras: dict[str, set[str]] = {}  # the extras pyproject asks of a dependency (ray[tune])
    for req in declared_requirements():
        declared[canonicalize_name(req.name)] = declared.get(canonicalize_name(req.name), SpecifierSet()) & req.specifier
        extras.setdefault(canonicalize_name(req.name), set()).update(req.extras)
    for name, version in pins.items():
        if name in declared:
            assert declared[name].contains(version, prereleases=True), (
                f"constraints.txt pins {name}=={version}, outside pyproject.toml's {name}{declared[name]}"
            )
    # pins of a dependency's dependency (mujoco-core of mujoco, sb3-contrib of rl_zoo3): a declared
    # distribution, installed at its pin, requires them, and the pin meets its requirement
    not_installed = []
    required_by: dict[str, list[tuple[str, SpecifierSet]]] = {}
    for dist in declared:
        try:
            installed = md.version(dist)
        except md.PackageNotFoundError:
            not_installed.append(dist)
            continue
        for line in md.requires(dist) or []:
            req = Requirement(line)
            if req.marker is not None and "extra" in str(req.marker):
                if not any(req.marker.evaluate({"extra": e}) for e in extras.get(dist, ())):
                    continue  # an extra of the dependency that pyproject does not ask for
            at_pin = dist not in pins or base_version(installed) == pins[dist]
            required_by.setdefault(canonicalize_name(req.name), []).append((dist, req.specifier if at_pin else SpecifierSet()))
    for name, version in pins.items():
        if name in declared:
            continue
        if name not in required_by:
            if not_installed:
                pytest.skip(f"cannot tell what requires {name}: {', '.join(not_installed)} not installed")
            pytest.fail(f"constraints.txt pins {name}, which neither pyproject.toml nor a declared dependency requires")
        for dist, spec in required_by[name]:
            assert spec.contains(version, prereleases=True), (
                f"constraints.txt pins {name}=={version}; {dist} requires {name}{spec}"
            )


def test_torch_is_pinned_where_pyproject_pins_it():
    """The CPU build on disk: pyproject's ``torch==`` and constraints.txt name the same release."""
    torch = [r for r in declared_requirements() if canonicalize_name(r.name) == "torch"]
    assert [str(r.specifier) for r in torch] == [f"=={read_pins()['torch']}"]


def test_make_setup_installs_from_the_constraints():
    makefile = (ROOT / "Makefile").read_text()
    assert re.search(r"^CONSTRAINTS := constraints\.txt$", makefile, re.M)
    recipe = makefile.split("$(STAMP): ", 1)[1].split("\n\n", 1)[0]
    installs = [line for line in recipe.splitlines() if "pip install" in line and "--upgrade pip" not in line]
    assert len(installs) == 2 and all("-c $(CONSTRAINTS)" in line for line in installs), installs
