"""The command line as a new user meets it: help texts, start-up imports, section bounds,
the labels of ``pantors tf``.

The references are the parser itself (every subcommand and option documented), the
standard library's ``sys.modules`` (what a command imported), the paper's line (2 spans
of 50 m = 100 m) and the order of the coefficient arrays of
:func:`pantors.transfer_functions` (descending powers of s, as ``numpy.polyval``).
Start-up *time* is measured by ``benchmarks/bench_cli_start.py``, not here.
"""

from __future__ import annotations

import argparse
import json
import subprocess
from pathlib import Path

import numpy as np
import pytest

import pantors
from pantors.cli import build_parser, main


def _subparsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return dict(action.choices)
    raise AssertionError("the parser has no subcommands")


def test_every_subcommand_and_option_has_a_help_text() -> None:
    # Reference: the parser; exact (a non-empty description per subcommand, a non-empty
    # help per option).
    subs = _subparsers(build_parser())
    assert set(subs) >= {"paper", "run", "config", "tf", "validate", "identify"}
    for name, sub in subs.items():
        assert sub.description and len(sub.description) > 40, name
        for action in sub._actions:
            assert action.help and action.help != argparse.SUPPRESS, (name, action.dest)


def test_run_help_has_a_description(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as info:
        main(["run", "--help"])
    assert info.value.code == 0
    assert "cost function CF" in capsys.readouterr().out


def _imported_modules(python: str, env: dict[str, str], argv: list[str]) -> set[str]:
    code = (
        "import contextlib, io, json, sys\n"
        "from pantors.cli import main\n"
        "with contextlib.redirect_stdout(io.StringIO()):\n"
        "    try:\n"
        f"        main({argv!r})\n"
        "    except SystemExit:\n"
        "        pass\n"
        "print(json.dumps(sorted(sys.modules)))\n"
    )
    proc = subprocess.run([python, "-c", code], capture_output=True, text=True, env=env, check=True)
    return set(json.loads(proc.stdout.splitlines()[-1]))


def test_help_imports_no_numerical_library(python: str, package_env: dict[str, str]) -> None:
    # Reference: sys.modules after `pantors --help`; exact. numpy, scipy, matplotlib and
    # the compiled core are what made every call slow (issue 16).
    modules = _imported_modules(python, package_env, ["--help"])
    heavy = {"numpy", "scipy", "matplotlib", "pantors._core", "pantors.identify"}
    assert not heavy & modules


def test_config_imports_neither_scipy_nor_matplotlib(
    python: str, package_env: dict[str, str]
) -> None:
    # `pantors config` needs numpy (the schema checks arrays) and the compiled core (which
    # owns the schema, issue 13), nothing heavier.
    modules = _imported_modules(python, package_env, ["config"])
    assert "pantors.config" in modules
    assert not {m for m in modules if m.split(".")[0] in {"scipy", "matplotlib"}}


def test_every_public_name_resolves() -> None:
    # The package imports its submodules lazily: every name of __all__ must still resolve
    # and be listed by dir().
    for name in pantors.__all__:
        assert getattr(pantors, name) is not None, name
        assert name in dir(pantors), name
    assert pantors.identify.fit_pantograph is not None
    with pytest.raises(AttributeError, match="no attribute 'nonexistent'"):
        _ = pantors.nonexistent  # type: ignore[attr-defined]


def test_identify_choices_are_checked_lazily(capsys: pytest.CaptureFixture[str]) -> None:
    # The --kind choices come from pantors.identify.KINDS on first use.
    with pytest.raises(SystemExit) as info:
        main(["identify", "x.csv", "--kind", "mobility"])
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert "invalid choice: 'mobility'" in err and "'accelerance'" in err


@pytest.mark.parametrize("command", ["run", "paper"])
def test_section_beyond_the_line_is_an_error(
    command: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # Reference: the paper's line, 2 spans of 50 m = 100 m. `--section 0 500` must fail
    # before any run (exit 2), naming the section and the line's length.
    out = tmp_path / "study"
    argv = ["run", "--speed", "300"] if command == "run" else ["paper", "--out", str(out)]
    assert main([*argv, "--section", "0", "500"]) == 2
    err = capsys.readouterr().err
    assert "--section 0 500" in err and "100 m long" in err
    assert not out.exists()


def test_reversed_section_is_an_error(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", "--speed", "300", "--section", "60", "40"]) == 2
    assert "X_FROM must be below X_TO" in capsys.readouterr().err


def test_section_outside_the_run_is_an_error(capsys: pytest.CaptureFixture[str]) -> None:
    # Within the line, but the run stops at x_end = 10 m: nothing to evaluate.
    argv = ["run", "--speed", "300", "--set", "x_end=10", "--section", "50", "90"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "lies outside the run" in err and "x_end = 10 m" in err


@pytest.mark.core
def test_section_partly_outside_the_run_warns(capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["run", "--speed", "300", "--set", "x_end=10", "--section", "5", "50"]
    assert main(argv) == 0
    captured = capsys.readouterr()
    assert "reaches beyond the run" in captured.err and "cover 5-10 m only" in captured.err
    assert "CF (eq. 2" in captured.out and "5-50 m" in captured.out


@pytest.mark.core
def test_tf_labels_the_powers_of_s(capsys: pytest.CaptureFixture[str]) -> None:
    # Reference: pantors.transfer_functions() (descending powers of s); the printed order
    # of each array is its length - 1, and the values are those of the API to 6 digits.
    assert main(["tf"]) == 0
    out = capsys.readouterr().out
    assert "descending powers of s" in out
    tfs = pantors.transfer_functions()
    for name, tf in tfs.items():
        assert f"\n{name}: " in out
        for part in ("num", "den"):
            order = len(tf[part]) - 1
            label = f"  {part} (s^{order} .. s^0): " if order else f"  {part} (s^0): "
            line = next(
                row for row in out.split(f"\n{name}: ", 1)[1].splitlines() if row.startswith(label)
            )
            printed = [float(x) for x in line[len(label) :].split()]
            np.testing.assert_allclose(printed, tf[part], rtol=1e-5)
