"""Packaging: the license, the long description, and the test command in two places.

References: pyproject.toml and the files of the repository (exact checks); the wheel's
contents are checked by hand with `unzip -l` (see the README's set-up section).
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

import pytest

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def project() -> dict:
    return tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]


def test_license_file_is_mit_and_goes_into_the_wheel(project: dict) -> None:
    text = (ROOT / "LICENSE").read_text(encoding="utf-8")
    assert text.startswith("MIT License") and "Copyright (c) 2026 the pantors developers" in text
    assert project["license"] == "MIT"
    assert project["license-files"] == ["LICENSE"]  # maturin puts it in .dist-info/licenses


def test_long_description_has_no_relative_links(project: dict) -> None:
    # A package index renders the long description without the repository beside it:
    # no images, and every link absolute.
    text = (ROOT / project["readme"]).read_text(encoding="utf-8")
    assert "![" not in text
    for target in re.findall(r"\]\(([^)]+)\)", text):
        assert re.match(r"https?://", target), target


def test_readme_test_command_is_the_ci_script() -> None:
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    lines = readme.splitlines()
    command = next(line for line in lines if "python3 -m venv .venv-test" in line)
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8").strip().splitlines()[-1]
    assert command == ci
    assert "mkdocs build --strict" in command and "--quiet" not in command
    assert "&" not in command.replace("&&", "")  # every step in sequence, each one gating


def test_paper_results_are_ignored_by_git() -> None:
    # Command 1 writes paper-results/: it must not show up as an untracked folder.
    assert "/paper-results/" in (ROOT / ".gitignore").read_text(encoding="utf-8").split()
