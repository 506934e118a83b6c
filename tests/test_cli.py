"""The ``pantors`` command line.

The error paths and the config commands need no compiled extension (validation happens
before the core is called); the run and paper commands are marked ``core``.
"""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

import pantors
from pantors.cli import main


def test_config_list(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["config", "--list"]) == 0
    assert "paper2013" in capsys.readouterr().out.split()


def test_config_toml_is_a_loadable_scenario(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["config", "--toml", "--speed", "320", "--set", "solver.dt=5e-5"]) == 0
    path = tmp_path / "dump.toml"
    path.write_text(capsys.readouterr().out, encoding="utf-8")
    cfg = pantors.resolve_config(path)
    assert cfg["speed_kmh"] == 320.0 and cfg["solver"]["dt"] == 5e-5


def test_config_schema(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["config", "--schema"]) == 0
    assert "`solver.dt`" in capsys.readouterr().out


def test_bad_override_exits_2_with_a_message(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["config", "--set", "solver.dt=-1"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("pantors: error: solver.dt = -1 is invalid")


def test_run_with_a_negative_speed_exits_2(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", "--speed", "-5"]) == 2
    assert "speed_kmh = -5.0 is invalid" in capsys.readouterr().err


def test_run_with_an_unknown_control_lists_the_valid_ones(
    capsys: pytest.CaptureFixture[str],
) -> None:
    assert main(["run", "--speed", "300", "--control", "pid"]) == 2
    err = capsys.readouterr().err
    assert "unknown control 'pid'" in err and "'vc'" in err


def test_run_with_a_bad_scenario_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "bad.toml"
    path.write_text("speed_kmh = [\n", encoding="utf-8")
    assert main(["run", "--speed", "300", "--scenario", str(path)]) == 2
    assert "bad.toml" in capsys.readouterr().err


def test_paper_with_an_unknown_key_fails_before_running(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["paper", "--out", str(tmp_path / "o"), "--set", "wire.tensoin=1"]) == 2
    assert "wire.tensoin" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_no_traceback_for_config_errors(python: str, package_env: dict[str, str]) -> None:
    proc = subprocess.run(
        [python, "-m", "pantors", "run", "--speed", "nan"],
        capture_output=True,
        text=True,
        env=package_env,
        check=False,
    )
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert "speed_kmh = nan is invalid" in proc.stderr


def test_version(python: str, package_env: dict[str, str]) -> None:
    proc = subprocess.run(
        [python, "-m", "pantors", "--version"],
        capture_output=True,
        text=True,
        env=package_env,
        check=True,
    )
    assert proc.stdout.startswith("pantors ")


@pytest.mark.core
def test_run_prints_metrics_and_writes_files(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    plot, save = tmp_path / "case.png", tmp_path / "case.npz"
    args = ["run", "--speed", "300", "--control", "vc", "--set", "x_end=10"]
    assert main([*args, "--plot", str(plot), "--save", str(save)]) == 0
    out = capsys.readouterr().out
    assert "CF (eq. 2" in out and "contact loss" in out and "N m" in out
    assert plot.stat().st_size > 1000
    r = pantors.CaseResult.load(save)
    assert r.speed_kmh == 300.0 and r.control == "vc" and r.params["x_end"] == 10.0


@pytest.mark.core
def test_run_json(capsys: pytest.CaptureFixture[str]) -> None:
    import json

    assert main(["run", "--speed", "200", "--set", "x_end=5", "--json"]) == 0
    payload = json.loads(capsys.readouterr().out)
    assert payload["speed_kmh"] == 200.0
    assert payload["metrics"]["cf"] > 0


@pytest.mark.core
def test_run_that_does_not_converge_exits_1(capsys: pytest.CaptureFixture[str]) -> None:
    # Relies on the same core behaviour as test_run_case's ConvergenceError test.
    args = ["run", "--speed", "300", "--set", "x_end=5", "--set", "solver.max_iterations=1"]
    args += ["--set", "solver.dt=1e-3", "--set", "output.interval=1e-3"]
    assert main([*args, "--set", "solver.tolerance=1e-30"]) == 1
    assert "did not converge" in capsys.readouterr().err


@pytest.mark.core
def test_console_script_paper_short(
    tmp_path: Path, python: str, package_env: dict[str, str]
) -> None:
    out = tmp_path / "study"
    proc = subprocess.run(
        [
            python,
            "-m",
            "pantors",
            "paper",
            "--out",
            str(out),
            "--speeds",
            "300",
            "--set",
            "x_end=10",
            "--workers",
            "2",
        ],
        capture_output=True,
        text=True,
        env=package_env,
        check=False,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr
    for name in [
        "contact_force_300kmh.png",
        "cost_function.png",
        "contact_loss.png",
        "results.csv",
        "results.md",
        "study.json",
    ]:
        assert (out / name).exists(), name
    assert "| 300 | none |" in proc.stdout
    assert "pantors paper:" in proc.stderr  # the progress bar (tqdm) of the study engine
    assert "4 case(s) run, 0 finished before" in proc.stdout
    assert (out / "cases.zarr").is_dir()
    # The same command again: the tables exist, so it needs --overwrite (exit 2); with
    # it, the store's 4 cases (2 inputs, 2 controls) are reused, none
    # recomputed, and the table is the same.
    again = subprocess.run(proc.args, capture_output=True, text=True, env=package_env, check=False)
    assert again.returncode == 2 and "--overwrite" in again.stderr
    again = subprocess.run(
        [*proc.args, "--overwrite"], capture_output=True, text=True, env=package_env, check=False
    )
    assert again.returncode == 0, again.stderr
    assert "0 case(s) run, 4 finished before" in again.stdout
    table = proc.stdout.split("\n4 case(s) run")[0]
    assert "| 300 | none |" in table and table in again.stdout
