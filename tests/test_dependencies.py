"""The packaging, checked without installing anything: a client needs only zenoh and msgspec, and
the locks (requirements/) hold every range of pyproject.toml, the newest lock inside each range,
the oldest at each lower bound, every package with its hashes (docs/dependencies.md)."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

import pytest
from packaging.requirements import Requirement
from packaging.specifiers import Specifier
from packaging.utils import canonicalize_name
from packaging.version import Version

ROOT = Path(__file__).resolve().parents[1]
PROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]
LOCK, OLDEST = ROOT / "requirements" / "lock.txt", ROOT / "requirements" / "oldest.txt"


def direct() -> list[Requirement]:
    """Every requirement pyproject.toml names (base and extras) and what builds the project."""
    extras = PROJECT["optional-dependencies"].values()
    names = [*PROJECT["dependencies"], *(r for extra in extras for r in extra)]
    build = (ROOT / "requirements" / "build.in").read_text(encoding="utf-8").splitlines()
    names += [line for line in build if line.strip() and not line.startswith("#")]
    return [Requirement(r) for r in names if not Requirement(r).name.startswith("lejon-bus")]


def pins(lock: Path) -> dict[str, tuple[Version, int]]:
    """name → (version, number of hashes) for every package of a lock (one line per package)."""
    text = lock.read_text(encoding="utf-8").replace("\\\n", " ")
    found: dict[str, tuple[Version, int]] = {}
    for line in text.splitlines():
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        m = re.match(r"([A-Za-z0-9._-]+)==(\S+)", line)
        assert m, f"{lock.name}: not an exact pin: {line[:80]}"
        name = canonicalize_name(m.group(1))
        assert name not in found, f"{lock.name}: {name} pinned twice"
        found[name] = (Version(m.group(2)), line.count("--hash=sha256:"))
    return found


def test_a_client_needs_only_zenoh_and_msgspec() -> None:
    assert sorted(Requirement(r).name for r in PROJECT["dependencies"]) == ["eclipse-zenoh", "msgspec"]
    extras = PROJECT["optional-dependencies"]
    assert {"numpy", "numba"} == {Requirement(r).name for r in extras["sim"]}
    assert {"sim", "web", "fit", "plot", "hardware", "record", "dev"} == extras.keys()


@pytest.mark.parametrize("lock", [LOCK, OLDEST], ids=["lock", "oldest"])
def test_every_locked_package_has_an_exact_version_and_its_hashes(lock: Path) -> None:
    locked = pins(lock)
    assert len(locked) > 40  # the transitive closure, not only what pyproject.toml names
    assert [name for name, (_, hashes) in locked.items() if hashes == 0] == []


def test_the_lock_holds_every_range_at_a_version_inside_it() -> None:
    locked = pins(LOCK)
    for requirement in direct():
        name = canonicalize_name(requirement.name)
        assert name in locked, f"{name} is not in {LOCK.name}: run make upgrade"
        assert requirement.specifier.contains(locked[name][0]), f"{name} {locked[name][0]} {requirement}"


def test_the_oldest_lock_holds_every_lower_bound() -> None:
    locked = pins(OLDEST)
    for requirement in direct():
        lower = [Specifier(str(s)) for s in requirement.specifier if s.operator == ">="]
        assert len(lower) == 1, f"{requirement}: every range has one lower bound"
        name = canonicalize_name(requirement.name)
        assert locked[name][0] == Version(lower[0].version), f"{name}: {locked[name][0]} is not {lower[0]}"


def test_the_tested_python_is_the_one_required_and_the_build_backend_is_locked() -> None:
    assert PROJECT["requires-python"] == ">=3.11,<3.12"
    assert "Python 3.11" in (ROOT / "README.md").read_text(encoding="utf-8")
    build = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["build-system"]["requires"]
    assert [str(r) for r in direct() if r.name == "setuptools"] == build


def test_ci_runs_the_readmes_test_command_and_make_installs_from_the_lock() -> None:
    ci = [line for line in (ROOT / ".ci" / "run").read_text().splitlines() if line and line[0] != "#"]
    assert ci[-1] == "make test"
    assert "make test " in (ROOT / "README.md").read_text(encoding="utf-8")
    makefile = (ROOT / "Makefile").read_text(encoding="utf-8")
    assert "--require-hashes --no-deps" in makefile and "LOCK := requirements/lock.txt" in makefile
