"""The release's version is one number: pyproject.toml's, ``hadq_env.__version__``, the newest
CHANGELOG.md entry and the env card's Version History agree, and the sdist is told to carry
what the tests need (``.ci/stages/10-release-build`` builds it and runs the tests from it)."""

from __future__ import annotations

import re
import sys
from pathlib import Path

import hadq_env
from hadq_env import rescue_v0

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[2]
VERSION = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]["version"]


def changelog_versions() -> list[str]:
    text = (ROOT / "CHANGELOG.md").read_text(encoding="utf-8")
    return re.findall(r"^## (\d+\.\d+\.\d+)\s*$", text, re.M)


def card_history() -> list[tuple[str, str]]:
    """(environment version, package version) per line of the env card's Version History."""
    history = (rescue_v0.__doc__ or "").split("## Version History\n", 1)[1]
    lines = [line for line in history.splitlines() if line.strip()]
    entries = [re.fullmatch(r"- (v\d+): .+ \((\d+\.\d+\.\d+)\)", line) for line in lines]
    assert all(entries), f"Version History lines must read '- vN: what changed (X.Y.Z)': {lines}"
    return [(m.group(1), m.group(2)) for m in entries if m]


def test_version_is_the_same_everywhere():
    assert hadq_env.__version__ == VERSION
    versions = changelog_versions()
    assert versions, "CHANGELOG.md has no '## X.Y.Z' entry"
    assert versions[0] == VERSION, (
        f"the newest CHANGELOG.md entry is {versions[0]}, pyproject.toml says {VERSION}"
    )
    assert len(set(versions)) == len(versions), "a version is listed twice in CHANGELOG.md"


def test_env_card_history_follows_the_changelog():
    history = card_history()
    assert history[0][0] == "v0"
    assert rescue_v0.__name__.endswith(f"_{history[-1][0]}"), "the newest card entry is this module's version"
    released = changelog_versions()
    for env_version, package_version in history:
        assert package_version in released, f"{env_version} came with {package_version}, not in CHANGELOG.md"
    newest = max(tuple(map(int, v.split("."))) for _, v in history)
    assert newest <= tuple(map(int, VERSION.split(".")))


def test_sdist_carries_the_tests_and_what_they_read():
    manifest = (ROOT / "MANIFEST.in").read_text(encoding="utf-8").splitlines()
    for line in ("graft tests", "graft baselines", "graft docs", "include CHANGELOG.md LICENSE README.md"):
        assert line in manifest
    for name in ("conftest.py", "helpers.py", "__init__.py"):  # the tests import their helpers as a package
        assert (ROOT / "tests" / name).is_file()
