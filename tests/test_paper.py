"""The paper's study: tables and figures, through the study engine, and its resume.

The synthetic tests run the engine in this process (``workers=0``) with
``pantors.simulation.run_case`` (the function the engine's ``compute_case`` calls)
replaced by synthetic results, to check the writing of the study's files, the resume after
an interrupt and the overwrite rules without the compiled extension. References: the
functions of :mod:`pantors.metrics` on the same synthetic result (tolerance: pytest.approx's
default relative 1e-6, the values pass through JSON, which is exact, and CSV text, which
prints the full repr) and the counts of calls of the fake run_case (exact). The last test
runs the real study on a short line (marked ``core``).
"""

from __future__ import annotations

import csv
import os
from pathlib import Path
from typing import Any

import pytest

import pantors
import pantors.simulation
from conftest import make_result
from pantors import paper
from pantors.errors import OutputFileError
from pantors.study import StudyStoreError, case_records

FILES = {
    "results.csv",
    "results.md",
    "contact_force_300kmh.png",
    "contact_force_400kmh.png",
    "cost_function.png",
    "contact_loss.png",
    "study.json",
}


def _fake(monkeypatch: pytest.MonkeyPatch, fail: str | None = None) -> list[tuple[Any, ...]]:
    """Replace the run by a synthetic result; return the list of the calls made.

    Each call is recorded as (body_vibration.kind, speed, control); ``fail``: the control
    whose runs raise a ConvergenceError.
    """
    calls: list[tuple[Any, ...]] = []

    def fake_run_case(speed: float, control: Any = None, **kw: Any) -> pantors.CaseResult:
        config = kw["scenario"]
        kind = config["control"]["kind"]
        calls.append((config["body_vibration"]["kind"], float(speed), kind))
        if kind == fail:
            raise pantors.ConvergenceError("no convergence", 0.1, 1000, 1.0)
        return make_result(n=201, speed_kmh=speed, control=kind)

    monkeypatch.setattr(pantors.simulation, "run_case", fake_run_case)
    monkeypatch.setattr(paper._native, "core", lambda *_: None)
    return calls


def _read_csv(path: Path) -> list[dict[str, str]]:
    with path.open(encoding="utf-8") as handle:
        return list(csv.DictReader(handle))


def test_study_files_from_synthetic_cases(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    # Checks: every case runs once through the engine, every file is written, and each
    # number of the table is the pantors.metrics value of the case (approx, rel 1e-6).
    calls = _fake(monkeypatch)
    study = paper.run_study(
        tmp_path, speeds=[300, 400], workers=0, progress=False, inputs=("default",)
    )
    assert sorted(c[1:] for c in calls) == [
        (300.0, "none"),
        (300.0, "vc"),
        (400.0, "none"),
        (400.0, "vc"),
    ]
    assert {p.name for p in study.files} == FILES
    assert study.store == tmp_path / paper.STORE_NAME and study.store.is_dir()
    assert study.study_run is not None
    assert study.study_run.computed == 4 and study.study_run.skipped == 0
    rows = _read_csv(tmp_path / "results.csv")
    assert [(r["speed_kmh"], r["control"]) for r in rows] == [
        ("300.0", "none"),
        ("300.0", "vc"),
        ("400.0", "none"),
        ("400.0", "vc"),
    ]
    expected = make_result(n=201, speed_kmh=300.0)
    row = rows[0]
    assert float(row["cf_Nm"]) == pytest.approx(pantors.cost_function(expected))
    assert float(row["cf_full_Nm"]) == pytest.approx(pantors.cost_function_full(expected))
    spread = pantors.cost_function_phase_spread(expected)
    assert float(row["cf_phase_min_Nm"]) == pytest.approx(spread.minimum)
    assert float(row["cf_phase_max_Nm"]) == pytest.approx(spread.maximum)
    zones = pantors.end_zones(expected)
    assert zones is not None
    in_zones = sum(
        pantors.cost_function_full(expected, 54.0, z)
        for z in (zones.run_in, zones.run_out)
        if z is not None and z[1] > z[0]
    )
    share = 100.0 * in_zones / pantors.cost_function_full(expected, 54.0, "whole")
    assert float(row["cf_full_end_zones_percent"]) == pytest.approx(share)
    assert float(row["contact_loss_percent"]) == pytest.approx(
        100.0 * pantors.contact_loss_ratio(expected)
    )
    stats = pantors.statistics(expected, lowpass_hz=20.0)
    assert float(row["std_N"]) == pytest.approx(stats.std)
    assert float(row["mean_plus_3sigma_N"]) == pytest.approx(stats.mean_plus_3sigma)
    # The per-case stats come from the engine's record of the run.
    assert int(row["steps"]) == expected.stats["steps"]
    assert int(row["newton_iterations"]) == expected.stats["newton_iterations"]
    assert float(row["wall_time_s"]) == pytest.approx(expected.wall_time)
    assert row["warnings"] == "; ".join(expected.warnings)
    assert row["input"] == "default"
    md = (tmp_path / "results.md").read_text(encoding="utf-8")
    assert "| 300 | none |" in md and "CF full change (%)" in md
    assert "eq. (2) phases min-max" in md and "End zones" in md
    for png in ("cost_function.png", "contact_force_300kmh.png"):
        assert (tmp_path / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_study_with_two_body_inputs(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    # The preset's input made distinct from the stress input (body_vibration.kind = none):
    # both run, each with its rows, VC table and figures; the stress input's overrides are
    # the 3 mm random sine.
    calls = _fake(monkeypatch)
    study = paper.run_study(
        tmp_path,
        speeds=[300],
        workers=0,
        progress=False,
        overrides={"body_vibration.kind": "none"},
    )
    assert sorted(calls) == [
        ("none", 300.0, "none"),
        ("none", 300.0, "vc"),
        ("random_sine", 300.0, "none"),
        ("random_sine", 300.0, "vc"),
    ]
    assert [(r["input"], r["control"]) for r in study.rows] == [
        ("default", "none"),
        ("default", "vc"),
        ("stress", "none"),
        ("stress", "vc"),
    ]
    names = {p.name for p in study.files}
    assert {"cost_function.png", "cost_function_stress.png"} <= names
    assert {"contact_force_300kmh.png", "contact_force_300kmh_stress.png"} <= names
    md = (tmp_path / "results.md").read_text(encoding="utf-8")
    assert md.count("VC against no control") == 2
    assert "stress input: random sine, 3 mm" in md
    assert paper.STRESS_INPUT["body_vibration.amplitude"] == 0.003


def test_identical_inputs_run_once(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    # A scenario whose own body vibration is the stress input: the cases run once (the
    # engine computes equal configurations once).
    calls = _fake(monkeypatch)
    study = paper.run_study(
        tmp_path, speeds=[300], workers=0, progress=False, overrides=dict(paper.STRESS_INPUT)
    )
    assert sorted(c[1:] for c in calls) == [(300.0, "none"), (300.0, "vc")]
    assert [r["input"] for r in study.rows] == ["default", "default", "stress", "stress"]
    md = (tmp_path / "results.md").read_text(encoding="utf-8")
    assert "Resolves to the same configuration as `default`" in md
    with pytest.raises(ValueError, match="unknown body input"):
        paper.run_study(tmp_path, speeds=[300], progress=False, inputs=("realistic",))


def test_the_engine_runs_the_configurations_of_build_config(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    # Checks (exact dict equality) that the study's specification resolves every case as
    # pantors.build_config does, also with overrides of the control (which build_config
    # applies after the control) and of the body vibration (before the input's).
    seen: list[dict[str, Any]] = []

    def fake_run_case(speed: float, control: Any = None, **kw: Any) -> pantors.CaseResult:
        seen.append(kw["scenario"])
        return make_result(n=201, speed_kmh=speed, control=kw["scenario"]["control"]["kind"])

    monkeypatch.setattr(pantors.simulation, "run_case", fake_run_case)
    overrides = {"control.saturation": 80.0, "body_vibration.kind": "none", "x_end": 20.0}
    paper.run_study(
        tmp_path, speeds=[300], controls=["vc"], workers=0, progress=False, overrides=overrides
    )
    expected = [
        pantors.build_config(300.0, "vc", overrides={**overrides, **paper.INPUTS[n]})
        for n in ("default", "stress")
    ]
    assert sorted(seen, key=str) == sorted(expected, key=str)
    assert all(c["control"]["saturation"] == 80.0 for c in seen)


def test_study_records_a_failed_case(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    _fake(monkeypatch, fail="vc")
    study = paper.run_study(tmp_path, speeds=[300], workers=0, progress=False, inputs=("default",))
    assert [r["control"] for r in study.failed] == ["vc"]
    assert "ConvergenceError" in study.failed[0]["error"]
    assert (tmp_path / "results.md").exists()


def test_study_validates_before_running(tmp_path: Path) -> None:
    with pytest.raises(pantors.ConfigError):
        paper.run_study(tmp_path / "x", speeds=[-1.0], progress=False)
    assert not (tmp_path / "x").exists()


def test_interrupted_study_resumes_without_recomputing(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    # Checks (exact counts): a Ctrl-C after 3 of the 8 cases leaves 3 cases in the store
    # and no table; the same call again runs only the other 5 and writes the tables; a
    # rerun of the finished study needs overwrite and then recomputes nothing and writes
    # the same tables (results.md and results.csv byte for byte).
    calls = _fake(monkeypatch)
    kw: dict[str, Any] = {"speeds": [300, 400], "workers": 0, "progress": False}
    stored: list[str] = []

    def interrupt(case: Any, record: dict[str, Any]) -> None:
        stored.append(case.hash)
        if len(stored) == 3:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        paper.run_study(tmp_path, on_case=interrupt, **kw)
    assert len(calls) == 3
    assert len(case_records(tmp_path / paper.STORE_NAME)) == 3
    assert not (tmp_path / "results.md").exists()
    calls.clear()
    study = paper.run_study(tmp_path, **kw)  # no overwrite needed: no table was written
    assert study.study_run is not None
    assert (study.study_run.computed, study.study_run.skipped) == (5, 3)
    assert len(calls) == 5
    assert len(study.rows) == 8 and not study.failed
    md = (tmp_path / "results.md").read_text(encoding="utf-8")
    table = (tmp_path / "results.csv").read_text(encoding="utf-8")
    calls.clear()
    with pytest.raises(OutputFileError, match="exists already"):
        paper.run_study(tmp_path, **kw)
    again = paper.run_study(tmp_path, overwrite=True, **kw)
    assert again.study_run is not None
    assert (again.study_run.computed, again.study_run.skipped) == (0, 8)
    assert calls == []
    assert (tmp_path / "results.md").read_text(encoding="utf-8") == md
    assert (tmp_path / "results.csv").read_text(encoding="utf-8") == table


def test_store_of_other_settings_is_replaced_only_with_overwrite(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    # An interrupted study at 300 km/h leaves its store; a study at 400 km/h into the same
    # folder refuses it (StudyStoreError naming the store) and, with overwrite, replaces it
    # and runs all its cases (exact counts).
    calls = _fake(monkeypatch)
    kw: dict[str, Any] = {"workers": 0, "progress": False, "inputs": ("default",)}

    def interrupt(case: Any, record: dict[str, Any]) -> None:
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        paper.run_study(tmp_path, speeds=[300], on_case=interrupt, **kw)
    with pytest.raises(StudyStoreError) as info:
        paper.run_study(tmp_path, speeds=[400], **kw)
    assert info.value.name == "out" and paper.STORE_NAME in info.value.value
    assert "overwrite" in str(info.value)
    calls.clear()
    study = paper.run_study(tmp_path, speeds=[400], overwrite=True, **kw)
    assert study.study_run is not None
    assert (study.study_run.computed, study.study_run.skipped) == (2, 0)
    assert sorted(c[1:] for c in calls) == [(400.0, "none"), (400.0, "vc")]


def test_a_symlinked_store_is_refused(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    _fake(monkeypatch)
    target = tmp_path / "elsewhere"
    target.mkdir()
    out = tmp_path / "study"
    out.mkdir()
    os.symlink(target, out / paper.STORE_NAME)
    for overwrite in (False, True):
        with pytest.raises(OutputFileError, match="symlink"):
            paper.run_study(out, speeds=[300], workers=0, progress=False, overwrite=overwrite)
    assert list(target.iterdir()) == []


@pytest.mark.core
def test_real_short_study(tmp_path: Path) -> None:
    study = paper.run_study(
        tmp_path,
        speeds=[300, 400],
        overrides={"x_end": 10.0},
        workers=2,
        progress=False,
        inputs=("default",),
    )
    assert not study.failed
    assert len(study.rows) == 4
    for row in study.rows:
        assert row["cf_Nm"] > 0 and 0 <= row["contact_loss_percent"] <= 100
        assert row["cf_phase_min_Nm"] <= row["cf_Nm"] <= row["cf_phase_max_Nm"]
        assert row["cf_full_Nm"] > 0
        assert row["steps"] > 0 and row["newton_iterations"] >= row["steps"]
    assert "supercritical" in next(r for r in study.rows if r["speed_kmh"] == 400)["warnings"]
