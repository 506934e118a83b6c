"""pantors.study: specifications, the engine on a real Dask LocalCluster, the store.

References and tolerances:

* The engine is checked against itself and against a plain loop: the same cases give
  bit-for-bit the same Dataset (``xarray.testing.assert_identical``, tolerance 0) in this
  process, on the local process pool and on a ``dask.distributed.LocalCluster`` with 2
  worker processes (loopback only), also when a worker is killed mid-sweep and when a
  sweep is interrupted and run again.
* The seeding scheme is checked against its documented formula (exact) and the
  distributions against their moments (4 standard errors).
* Every metric of the store, the new ones among them (``cf_full``, ``cf_phase_min``,
  ``cf_phase_max``, ``cf_full_end_zones``), equals the function of :mod:`pantors.metrics`
  on the same run (tolerance 0: the engine calls those functions), and so do the extras
  of each case's record (phase values, aliasing, solver statistics, positions).
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import pantors
import pantors.study as study
from pantors.errors import ConfigError, UnknownKeyError
from pantors.study.spec import RandomDimension, canonical_json

xr = pytest.importorskip("xarray")

# A short case of the paper's line: 0.2 s at coarse elements (~0.05-0.2 s of CPU each).
BASE = {
    "scenario": "paper2013",
    "overrides": {"duration": 0.2, "wire.element_length": 1.0},
}
# 2 speeds x 2 controls x 5 random tensions = 20 cases
SWEEP: dict[str, Any] = {
    "name": "test sweep",
    "seed": 12,
    "channels": ["contact_force"],
    "base": BASE,
    "grid": [
        {"key": "speed_kmh", "values": [200.0, 300.0]},
        {"key": "control.kind", "values": ["none", "vc"]},
    ],
    "random": [
        {
            "key": "wire.tension",
            "distribution": "normal",
            "mean": 19600.0,
            "std": 400.0,
            "samples": 5,
        },
    ],
}
N_CASES = 20


def _records(path: Path) -> int:
    return len(list((path / "study" / "cases").glob("*.json")))


# --------------------------------------------------------------------------------------
# Specifications (no core needed)
# --------------------------------------------------------------------------------------


def _spec(**changes: Any) -> dict[str, Any]:
    spec = json.loads(json.dumps(SWEEP))
    spec.update(changes)
    return spec


def test_spec_cases_and_axes() -> None:
    spec = study.load_spec(SWEEP)
    assert [a.name for a in spec.axes] == ["speed_kmh", "control.kind", "sample"]
    assert spec.shape == (2, 2, 5)
    cases = spec.cases()
    assert len(cases) == N_CASES
    case = cases[-1]
    assert case.coords == {"speed_kmh": 300.0, "control.kind": "vc", "sample": 4}
    assert case.config["control"] == {"kind": "vc"}
    assert case.config["wire"]["tension"] == spec.samples()["wire.tension"][4]
    assert case.config["duration"] == 0.2
    assert len({c.hash for c in cases}) == N_CASES


def test_case_hash_is_canonical_json_and_version() -> None:
    config = pantors.resolve_config("paper2013")
    reordered = dict(reversed(list(config.items())))
    h = study.case_hash(config, "0.1.0")
    assert h == study.case_hash(reordered, "0.1.0")
    expected = hashlib.sha256(
        canonical_json({"config": config, "pantors": "0.1.0"}).encode()
    ).hexdigest()
    assert h == expected
    assert h != study.case_hash(config, "0.2.0")
    changed = json.loads(json.dumps(config))
    changed["solver"]["dt"] = 1e-4
    assert h != study.case_hash(changed, "0.1.0")


def test_seeding_is_the_documented_formula_and_order_independent() -> None:
    dim = RandomDimension("wire.tension", "sample", "normal", {"mean": 0.0, "std": 1.0}, 10)
    key_id = int.from_bytes(hashlib.sha256(b"wire.tension").digest()[:8], "little")
    for i in (0, 3, 9):
        rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence(5, spawn_key=(key_id, i))))
        assert dim.draw(5, i) == rng.normal(0.0, 1.0)
    forward = [dim.draw(5, i) for i in range(10)]
    backward = [dim.draw(5, i) for i in reversed(range(10))][::-1]
    assert forward == backward
    small = study.load_spec(_spec(random=[{**SWEEP["random"][0], "samples": 2}]))
    large = study.load_spec(_spec(random=[{**SWEEP["random"][0], "samples": 3}]))
    assert small.samples()["wire.tension"] == large.samples()["wire.tension"][:2]
    other = study.load_spec(_spec(seed=13))
    assert other.samples() != large.samples()


@pytest.mark.parametrize(
    ("name", "params", "mean", "std"),
    [
        ("normal", {"mean": 2.0, "std": 0.5}, 2.0, 0.5),
        ("uniform", {"low": 1.0, "high": 3.0}, 2.0, 2.0 / np.sqrt(12.0)),
        (
            "lognormal",
            {"mu": 0.0, "sigma": 0.25},
            np.exp(0.25**2 / 2),
            np.sqrt((np.exp(0.25**2) - 1) * np.exp(0.25**2)),
        ),
        ("integers", {"low": 0, "high": 10}, 4.5, np.sqrt((10**2 - 1) / 12.0)),
    ],
)
def test_distribution_moments(name: str, params: dict[str, float], mean: float, std: float) -> None:
    # Reference: the distributions' analytic mean and std; tolerance 4 standard errors.
    n = 4000
    dim = RandomDimension("x", "sample", name, params, n)
    x = np.array([dim.draw(1, i) for i in range(n)], dtype=float)
    assert abs(x.mean() - mean) < 4 * std / np.sqrt(n)
    assert abs(x.std() - std) < 4 * std / np.sqrt(2 * n)


def test_truncated_normal_stays_in_its_bounds() -> None:
    dim = RandomDimension(
        "x", "sample", "truncnormal", {"mean": 0.0, "std": 1.0, "low": -0.5, "high": 2.0}, 500
    )
    x = np.array([dim.draw(3, i) for i in range(500)])
    assert x.min() >= -0.5 and x.max() <= 2.0
    assert x.min() < -0.4 and x.max() > 1.5


def test_dotted_keys_of_lists_trailing_and_cases_axes() -> None:
    spec = study.load_spec(
        {
            "base": {
                "scenario": "paper2013",
                "overrides": {"x_start": 20.0, "trailing": [{"distance": 10.0}], "duration": 0.3},
            },
            "grid": [
                {"key": "trailing.0.distance", "values": [5.0, 15.0]},
                {"key": "pantograph.masses.0", "values": [10.0, 12.0]},
                {
                    "axis": "variant",
                    "cases": [
                        {"label": "nominal"},
                        {"label": "stiff contact", "scale": {"contact.stiffness": 2.0}},
                        {"label": "vc", "set": {"control": {"kind": "vc", "saturation": 80.0}}},
                    ],
                },
            ],
        }
    )
    by = {
        (
            c.coords["trailing.0.distance"],
            c.coords["pantograph.masses.0"],
            c.coords["variant"],
        ): c.config
        for c in spec.cases()
    }
    config = by[15.0, 10.0, "stiff contact"]
    assert config["trailing"][0]["distance"] == 15.0
    assert config["pantograph"]["masses"] == [10.0, 5.0, 10.38]
    assert config["contact"]["stiffness"] == 2.0 * 39000.0
    assert by[5.0, 12.0, "vc"]["control"] == {"kind": "vc", "saturation": 80.0}


# The acceptance criteria: bad specifications fail before any case runs, naming the key.


@pytest.mark.parametrize(
    ("changes", "cls", "words"),
    [
        (
            {"grid": [{"key": "wire.tensoin", "values": [1.0]}]},
            study.UnknownStudyKeyError,
            ["wire.tensoin", "unknown key"],
        ),
        (
            {"grid": [{"key": "trailing.0.distance", "values": [1.0]}]},
            study.UnknownStudyKeyError,
            ["trailing.0.distance", "unknown key"],
        ),
        (
            {
                "random": [
                    {
                        "key": "wire.tensoin",
                        "distribution": "normal",
                        "mean": 1.0,
                        "std": 0.1,
                        "samples": 2,
                    }
                ]
            },
            study.UnknownStudyKeyError,
            ["wire.tensoin", "unknown key"],
        ),
        (
            {"grid": [{"key": "speed_kmh", "values": []}]},
            study.StudySpecError,
            ["speed_kmh", "empty value list"],
        ),
        (
            {
                "random": [
                    {
                        "key": "wire.tension",
                        "distribution": "gauss",
                        "mean": 1.0,
                        "std": 0.1,
                        "samples": 2,
                    }
                ]
            },
            study.UnknownDistributionError,
            ["wire.tension", "unknown distribution", "normal"],
        ),
        (
            {
                "random": [
                    {
                        "key": "wire.tension",
                        "distribution": "normal",
                        "mean": 19600.0,
                        "std": -1.0,
                        "samples": 2,
                    }
                ]
            },
            study.StudySpecError,
            ["wire.tension.std", "negative σ"],
        ),
        (
            {
                "random": [
                    {
                        "key": "wire.tension",
                        "distribution": "lognormal",
                        "mu": 0.0,
                        "sigma": -0.1,
                        "samples": 2,
                    }
                ]
            },
            study.StudySpecError,
            ["wire.tension.sigma", "negative σ"],
        ),
        (
            {"grid": [{"key": "speed_kmh", "values": [300.0, -5.0]}]},
            study.StudySpecError,
            ["speed_kmh", "-5.0"],
        ),
        ({"frobnicate": 1}, study.UnknownStudyKeyError, ["frobnicate", "unknown key"]),
    ],
)
def test_bad_specifications_fail_before_any_case_runs(
    tmp_path: Path, changes: dict[str, Any], cls: type, words: list[str]
) -> None:
    out = tmp_path / "r.zarr"
    with pytest.raises(cls) as info:
        study.run(_spec(**changes), out, workers=0, progress=False)
    assert isinstance(info.value, ConfigError)
    for word in words:
        assert word in str(info.value), (word, str(info.value))
    assert not out.exists()  # nothing ran, nothing was written
    if cls is study.UnknownStudyKeyError:
        assert isinstance(info.value, UnknownKeyError)


def test_output_path_that_is_not_a_store(tmp_path: Path) -> None:
    afile = tmp_path / "notes.txt"
    afile.write_text("mine")
    folder = tmp_path / "folder"
    folder.mkdir()
    (folder / "data.csv").write_text("1,2")
    for path in (afile, folder):
        with pytest.raises(study.StudyStoreError, match="exists and is not a study store"):
            study.run(SWEEP, path, workers=0, progress=False)
    assert afile.read_text() == "mine" and sorted(os.listdir(folder)) == ["data.csv"]
    with pytest.raises(study.StudyStoreError, match="not a study store"):
        study.open(folder)


# --------------------------------------------------------------------------------------
# The engine (needs the core); a real LocalCluster with 2 worker processes
# --------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def cluster_client() -> Any:
    distributed = pytest.importorskip("distributed")
    # The workers are new processes: they must import this same pantors.
    root = str(Path(pantors.__file__).resolve().parent.parent)
    old = os.environ.get("PYTHONPATH")
    os.environ["PYTHONPATH"] = os.pathsep.join([root, *filter(None, [old])])
    cluster = distributed.LocalCluster(
        n_workers=2,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        scheduler_port=0,
        dashboard_address=None,
        silence_logs=logging.ERROR,
    )
    client = distributed.Client(cluster)
    try:
        yield client
    finally:
        client.close()
        cluster.close()
        if old is None:
            os.environ.pop("PYTHONPATH", None)
        else:
            os.environ["PYTHONPATH"] = old


@pytest.fixture(scope="module")
def reference_store(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The sweep run in this process, one case after the other."""
    out = tmp_path_factory.mktemp("serial") / "serial.zarr"
    report = study.run(SWEEP, out, workers=0, progress=False)
    assert report.computed == N_CASES and report.failed == 0
    return out


@pytest.fixture(scope="module")
def reference(reference_store: Path) -> Any:
    return study.open(reference_store)


@pytest.mark.core
def test_serial_engine_equals_a_plain_loop(reference: Any, reference_store: Path) -> None:
    from pantors.metrics import cost_function_full, cost_function_phase_spread, summary

    assert (reference["status"] == 1).all()
    spec = study.load_spec(SWEEP)
    records = study.case_records(reference_store)
    for case in spec.cases():
        result = pantors.run_case(case.config["speed_kmh"], scenario=case.config)
        plain = summary(result, f_nominal=54.0)
        cell = reference.isel(dict(zip(reference["cf"].dims, case.index, strict=True)))
        assert float(cell["cf"]) == plain["cf"]
        assert float(cell["std"]) == plain["std"]
        assert float(cell["contact_loss"]) == plain["contact_loss_ratio"]
        assert json.loads(str(cell["config"].item())) == case.config
        # The metrics added for the paper's tables, against their pantors.metrics functions.
        spread = cost_function_phase_spread(result, 54.0, 0.02, "whole")
        assert float(cell["cf_full"]) == cost_function_full(result, 54.0, "whole")
        assert float(cell["cf_phase_min"]) == spread.minimum
        assert float(cell["cf_phase_max"]) == spread.maximum
        zones = pantors.end_zones(result)
        assert zones is not None and zones.run_in is not None and zones.run_out is not None
        in_zones = sum(cost_function_full(result, 54.0, z) for z in (zones.run_in, zones.run_out))
        assert float(cell["cf_full_end_zones"]) == in_zones
        record = records[case.hash]
        assert record["cf_phase_values"] == list(spread.values)
        assert record["aliasing"] == plain["aliasing"] and record["section"] is None
        assert record["stats"]["steps"] == result.stats["steps"]
        assert record["stats"]["newton_iterations"] == result.stats["newton_iterations"]
        assert record["holder_positions"] == result.holder_positions.tolist()
        assert record["support_positions"] == result.support_positions.tolist()
        assert record["run_wall_time"] > 0
    series = study.open_series(
        reference_store, {"speed_kmh": 300.0, "control.kind": "vc", "sample": 1}
    )
    case = next(c for c in spec.cases() if c.index == (1, 1, 1))
    result = pantors.run_case(case.config["speed_kmh"], scenario=case.config)
    np.testing.assert_array_equal(series["contact_force"].values, result.contact_force)
    np.testing.assert_array_equal(series["time"].values, result.time)


@pytest.mark.core
def test_local_pool_and_dask_give_the_same_dataset(
    tmp_path: Path, reference: Any, cluster_client: Any
) -> None:
    pool = study.run(SWEEP, tmp_path / "pool.zarr", workers=2, progress=False)
    assert pool.computed == N_CASES and pool.executor.startswith("local pool")
    on_dask = study.run(SWEEP, tmp_path / "dask.zarr", client=cluster_client, progress=False)
    assert on_dask.computed == N_CASES and on_dask.executor.startswith("dask")
    xr.testing.assert_identical(study.open(tmp_path / "pool.zarr"), reference)
    xr.testing.assert_identical(study.open(tmp_path / "dask.zarr"), reference)
    a = study.open_series(
        tmp_path / "dask.zarr", {"speed_kmh": 200.0, "control.kind": "none", "sample": 0}
    )
    b = study.open_series(
        tmp_path / "pool.zarr", {"speed_kmh": 200.0, "control.kind": "none", "sample": 0}
    )
    xr.testing.assert_identical(a, b)


def _killer(after: int) -> tuple[Any, list[int]]:
    """An on_case hook that SIGKILLs the worker process of the ``after``-th case."""
    killed: list[int] = []
    seen = [0]

    def hook(case: Any, record: dict[str, Any]) -> None:
        seen[0] += 1
        if seen[0] == after and not killed:
            pid = int(record["worker"].rsplit(":", 1)[1])
            os.kill(pid, signal.SIGKILL)
            killed.append(pid)

    return hook, killed


@pytest.mark.core
def test_paper_study_on_dask_equals_in_process(tmp_path: Path, cluster_client: Any) -> None:
    # pantors.paper.run_study through the engine on Dask (client=) and in this process
    # (workers=0): the same rows (exact), apart from the wall time of each run.
    from pantors import paper

    kw: dict[str, Any] = {
        "speeds": [300.0],
        "inputs": ("default",),
        "overrides": {"x_end": 5.0},
        "progress": False,
    }
    on_dask = paper.run_study(tmp_path / "dask", client=cluster_client, **kw)
    here = paper.run_study(tmp_path / "here", workers=0, **kw)
    assert on_dask.study_run is not None and on_dask.study_run.executor.startswith("dask")
    assert on_dask.study_run.computed == 2 and not on_dask.failed

    def strip(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
        return [{k: v for k, v in r.items() if k != "wall_time_s"} for r in rows]

    assert strip(on_dask.rows) == strip(here.rows)


@pytest.mark.core
def test_killed_dask_worker_loses_no_case(
    tmp_path: Path, reference: Any, cluster_client: Any
) -> None:
    out = tmp_path / "killed.zarr"
    hook, killed = _killer(after=3)
    report = study.run(SWEEP, out, client=cluster_client, progress=False, on_case=hook)
    assert killed, "no worker was killed"
    assert report.computed == N_CASES and report.failed == 0
    xr.testing.assert_identical(study.open(out), reference)
    cluster_client.wait_for_workers(2, timeout=60)  # the nanny restarted it


@pytest.mark.core
def test_killed_local_pool_worker_loses_no_case(tmp_path: Path, reference: Any) -> None:
    out = tmp_path / "killed-pool.zarr"
    hook, killed = _killer(after=3)
    report = study.run(SWEEP, out, workers=2, progress=False, on_case=hook)
    assert killed
    assert report.computed == N_CASES and report.failed == 0
    xr.testing.assert_identical(study.open(out), reference)


@pytest.mark.core
def test_interrupt_and_rerun_completes_the_rest(
    tmp_path: Path, reference: Any, cluster_client: Any
) -> None:
    out = tmp_path / "resumed.zarr"
    calls = [0]

    def interrupt(case: Any, record: dict[str, Any]) -> None:
        calls[0] += 1
        if calls[0] == 5:
            raise KeyboardInterrupt  # as Ctrl-C would, between two cases

    with pytest.raises(KeyboardInterrupt):
        study.run(SWEEP, out, client=cluster_client, progress=False, on_case=interrupt)
    assert _records(out) == 5
    partial = study.open(out)
    assert int((partial["status"] == 1).sum()) == 5
    report = study.run(SWEEP, out, client=cluster_client, progress=False)
    assert report.skipped == 5 and report.computed == N_CASES - 5
    xr.testing.assert_identical(study.open(out), reference)
    again = study.run(SWEEP, out, workers=0, progress=False)
    assert again.computed == 0 and again.skipped == N_CASES
    log = (out / "study" / "log.txt").read_text().splitlines()
    assert sum(" done " in line for line in log) == N_CASES  # each case computed once
    assert any(line.split("Z ", 1)[1].startswith("interrupted") for line in log)


@pytest.mark.core
def test_other_study_in_the_same_store_is_refused(tmp_path: Path, reference: Any) -> None:
    out = tmp_path / "one.zarr"
    study.run(
        _spec(grid=[{"key": "speed_kmh", "values": [300.0]}], random=[], seed=None),
        out,
        workers=0,
        progress=False,
    )
    with pytest.raises(study.StudyStoreError, match="different study"):
        study.run(SWEEP, out, workers=0, progress=False)


@pytest.mark.core
def test_cli_ctrl_c_then_rerun(tmp_path: Path, package_env: dict[str, str]) -> None:
    spec_file = tmp_path / "spec.toml"
    spec_file.write_text(
        'seed = 12\n[base]\nscenario = "paper2013"\n[base.overrides]\nduration = 0.3\n'
        '"wire.element_length" = 1.0\n[[grid]]\nkey = "speed_kmh"\n'
        'values = [200.0, 300.0]\n[[grid]]\nkey = "control.kind"\n'
        'values = ["none", "vc"]\n[[random]]\nkey = "wire.tension"\ndistribution = "normal"\n'
        "mean = 19600.0\nstd = 400.0\nsamples = 5\n",
        encoding="utf-8",
    )
    out = tmp_path / "cli.zarr"
    command = [
        sys.executable,
        "-m",
        "pantors",
        "study",
        "run",
        str(spec_file),
        "--out",
        str(out),
        "--workers",
        "2",
    ]
    proc = subprocess.Popen(
        command, env=package_env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        if out.exists() and _records(out) >= 3:
            break
        time.sleep(0.02)
    proc.send_signal(signal.SIGINT)
    _, stderr = proc.communicate(timeout=60)
    done = _records(out)
    if proc.returncode == 0:  # pragma: no cover - the sweep was faster than the signal
        pytest.skip("the sweep finished before the interrupt arrived")
    assert proc.returncode == 130, stderr
    assert "interrupted" in stderr and "run the same command again" in stderr
    assert 3 <= done < N_CASES
    rerun = subprocess.run(
        [*command[:-1], "0", "--no-progress"],
        env=package_env,
        capture_output=True,
        text=True,
        check=False,
        timeout=300,
    )
    assert rerun.returncode == 0, rerun.stderr
    assert f"{N_CASES - done} case(s) run, {done} finished before, 0 failed" in rerun.stdout
    status = subprocess.run(
        [sys.executable, "-m", "pantors", "study", "status", str(out)],
        env=package_env,
        capture_output=True,
        text=True,
        check=True,
    )
    assert f"{N_CASES} done, 0 failed, 0 not run" in status.stdout


@pytest.mark.core
def test_plots(tmp_path: Path, reference: Any) -> None:
    from pantors.study.plots import plot_study

    files = plot_study(reference, tmp_path / "figures", metrics=("std", "contact_loss"))
    assert [f.name for f in files] == [
        "std_vs_speed_kmh.png",
        "std_histogram.png",
        "contact_loss_vs_speed_kmh.png",
        "contact_loss_histogram.png",
    ]
    assert all(f.stat().st_size > 10_000 for f in files)


@pytest.mark.core
def test_spread_table_is_the_numpy_statistics_of_each_cell(
    reference: Any, reference_store: Path, package_env: dict[str, str]
) -> None:
    # Reference: numpy on the same Dataset values (5 samples per grid cell); the table
    # prints 4 significant digits, so each entry is compared after the same formatting.
    table = study.reports.spread_table(reference, ("std", "contact_loss"))
    rows = [line.split(" | ") for line in table.splitlines()[2:]]
    assert len(rows) == 2 * 4  # 2 metrics x (2 speeds x 2 controls)
    for row in rows:
        metric = row[0].lstrip("| ").split(" ")[0]
        speed, control = float(row[1]), row[2]
        x = reference[metric].sel({"speed_kmh": speed, "control.kind": control}).values
        x = (100.0 if metric == "contact_loss" else 1.0) * x
        expected = [
            x.size,
            x.mean(),
            np.std(x, ddof=1),
            *np.quantile(x, (0.05, 0.5, 0.95)),
            x.min(),
            x.max(),
        ]
        assert int(row[3]) == expected[0] == 5
        got = [r.rstrip(" |") for r in row[4:]]
        assert got == [f"{v:.4g}" for v in expected[1:]]
    with pytest.raises(ValueError, match="unknown metric 'nope'"):
        study.reports.spread_table(reference, ("nope",))
    out = subprocess.run(
        [sys.executable, "-m", "pantors", "study", "status", str(reference_store), "--summary"],
        capture_output=True,
        text=True,
        env=package_env,
        check=True,
    ).stdout
    assert "| metric | speed_kmh | control.kind | n | mean |" in out
    assert "| contact_loss (%) | 300 | vc | 5 |" in out and "| uplift (mm) |" in out


@pytest.mark.core
def test_change_table_against_a_baseline_label(
    tmp_path: Path, package_env: dict[str, str]
) -> None:
    # One-at-a-time table: each label's value and its change from the baseline's, computed
    # here from the Dataset (percent for std, percentage points for the contact loss),
    # compared after the table's formatting.
    spec = {
        "base": BASE,
        "grid": [
            {"key": "speed_kmh", "values": [200.0, 300.0]},
            {
                "axis": "input",
                "cases": [
                    {"label": "preset"},
                    {"label": "T x1.1", "scale": {"wire.tension": 1.1}},
                ],
            },
        ],
    }
    out = tmp_path / "oat.zarr"
    study.run(spec, out, workers=0, progress=False)
    ds = study.open(out)
    table = study.reports.change_table(out, "input", "preset", ("std", "contact_loss"))
    blocks = table.split("speed_kmh = ")[1:]
    assert [b.split("\n")[0] for b in blocks] == ["200", "300"]
    for speed, block in zip((200.0, 300.0), blocks, strict=True):
        rows = {r.split(" | ")[0].lstrip("| "): r.split(" | ") for r in block.splitlines()[4:]}
        cell = ds.sel(speed_kmh=speed)
        s0, s1 = (float(cell["std"].sel(input=k)) for k in ("preset", "T x1.1"))
        l0, l1 = (100.0 * float(cell["contact_loss"].sel(input=k)) for k in ("preset", "T x1.1"))
        assert rows["preset"][1:] == [f"{s0:.4g}", "", f"{l0:.4g}", " |"]
        assert rows["T x1.1"][1:] == [
            f"{s1:.4g}",
            f"{100 * (s1 / s0 - 1):+.1f}",
            f"{l1:.4g}",
            f"{l1 - l0:+.2f} |",
        ]
    with pytest.raises(ConfigError, match="not a value of the axis"):
        study.reports.change_table(out, "input", "nope")
    with pytest.raises(ConfigError, match="not a grid axis"):
        study.reports.change_table(out, "sample", "preset")
    run = subprocess.run(
        [sys.executable, "-m", "pantors", "study", "status", str(out), "--against", "input"],
        capture_output=True,
        text=True,
        env=package_env,
    )
    assert run.returncode == 2 and "AXIS=VALUE" in run.stderr
    shown = subprocess.run(
        [sys.executable, "-m", "pantors", "study", "status", str(out), "--against",
         "input=preset", "--metrics", "std"],
        capture_output=True,
        text=True,
        env=package_env,
        check=True,
    ).stdout
    assert "| input | std (N) | change (%) |" in shown and "| T x1.1 |" in shown


@pytest.mark.core
def test_store_reads_back_by_its_own_field_names(tmp_path: Path) -> None:
    # A store keeps the names of its fields; one written with another metric list (an
    # older version's) must read back by those names, not shifted onto this version's.
    # Simulated by reversing the stored field order and its labels: the Dataset must
    # be the same, exactly.
    import shutil

    import zarr

    from pantors.study.store import _LABELS, FIELDS

    spec = {"base": BASE, "grid": [{"key": "speed_kmh", "values": [200.0, 300.0]}]}
    out = tmp_path / "s.zarr"
    study.run(spec, out, workers=0, progress=False)
    before = study.open(out)
    copy = tmp_path / "reversed.zarr"
    shutil.copytree(out, copy)
    group = zarr.open_group(str(copy), mode="r+")
    values = group["values"]
    values[...] = values[...][..., ::-1]
    group["field"].attrs[_LABELS] = json.dumps(list(reversed(FIELDS)))
    after = study.open(copy)
    for name in FIELDS:
        np.testing.assert_array_equal(after[name].values, before[name].values, err_msg=name)


def test_examples_are_valid_specifications() -> None:
    root = Path(__file__).resolve().parent.parent / "examples"
    sensitivity = study.load_spec(root / "en50318_sensitivity.toml")
    assert sensitivity.shape == (2, 18) and len(dict(sensitivity.iter_unique())) == 36
    both = next(c for c in sensitivity.cases() if c.coords["input"] == "both EA x2")
    assert both.config["wire"]["contact_wire"]["axial_stiffness"] == 2 * 1.5e7
    assert both.config["wire"]["messenger"]["axial_stiffness"] == 2 * 1.164e7
    dropper = study.load_spec(root / "dropper_tolerance.toml")
    case = next(iter(dropper.cases()))
    assert case.config["wire"]["irregularity"]["dropper_length_std"] == 0.005
    assert dropper.shape == (2, 100) and len(dict(dropper.iter_unique())) == 200


def test_relative_random_dimension_scales_the_base_value() -> None:
    spec = study.load_spec(
        {
            "seed": 3,
            "base": BASE,
            "random": [
                {
                    "key": "contact.stiffness",
                    "distribution": "uniform",
                    "low": 0.9,
                    "high": 1.1,
                    "samples": 4,
                    "relative": True,
                },
            ],
        }
    )
    factors = spec.samples()["contact.stiffness"]
    assert all(0.9 <= f <= 1.1 for f in factors)
    assert [c.config["contact"]["stiffness"] for c in spec.cases()] == [
        39000.0 * f for f in factors
    ]


@pytest.mark.core
def test_failed_case_is_stored_and_rerun_only_when_asked(tmp_path: Path) -> None:
    # solver.max_iterations = 1 with a residual tolerance of 1e-14 cannot converge.
    spec = {
        "base": BASE,
        "grid": [
            {
                "axis": "solver",
                "cases": [
                    {"label": "ok"},
                    {
                        "label": "no convergence",
                        "set": {
                            "solver.max_iterations": 1,
                            "solver.tolerance": 1e-14,
                            "solver.increment_tolerance": 0.0,
                            "solver.dt": 1e-3,
                        },
                    },
                ],
            }
        ],
    }
    out = tmp_path / "failed.zarr"
    report = study.run(spec, out, workers=0, progress=False)
    assert report.computed == 2 and report.failed == 1
    assert "ConvergenceError" in report.failures[0]
    ds = study.open(out)
    assert ds["status"].values.tolist() == [1, 2]
    assert np.isnan(float(ds["cf"].sel(solver="no convergence")))
    assert "ConvergenceError" in str(ds["error"].sel(solver="no convergence").item())
    assert study.run(spec, out, workers=0, progress=False).computed == 0
    again = study.run(spec, out, workers=0, progress=False, retry_failed=True)
    assert again.computed == 1 and again.skipped == 1 and again.failed == 1


def test_builtin_specs_run_the_cases_of_paper_and_validate() -> None:
    from pantors import paper as paper_study
    from pantors.simulation import build_config
    from pantors.validation import analysis_section

    assert {"paper", "en50318"} <= set(study.spec.builtin_specs())
    paper = study.load_spec("paper")
    assert paper.shape == (7, 2, 2)
    for case in paper.cases():
        speed, control = case.coords["speed_kmh"], case.coords["control"]
        overrides = paper_study.INPUTS[case.coords["input"]]
        assert case.config == build_config(speed, control, overrides=overrides)
    assert paper.metrics.f_nominal == 54.0 and paper.metrics.section is None
    # The same study as `pantors paper` with its defaults: the same store identity.
    defaults = paper_study._spec(
        paper_study.DEFAULT_SPEEDS,
        paper_study.DEFAULT_CONTROLS,
        paper_study.DEFAULT_INPUTS,
        "paper2013",
        None,
        None,
        54.0,
        0.02,
        20.0,
    )
    assert study.load_spec(defaults).fingerprint() == paper.fingerprint()
    en50318 = study.load_spec("en50318")
    for case in en50318.cases():
        assert case.config == build_config(case.coords["speed_kmh"], scenario="en50318")
        assert en50318.metrics.section == analysis_section(case.config)


@pytest.mark.core
def test_en50318_report_from_a_store(tmp_path: Path) -> None:
    # The mapping of the store's SI metrics onto the validation's quantities (uplift in mm,
    # contact loss in %), checked against pantors.validation.compare on the same values.
    from pantors.validation import compare

    spec = {"base": BASE, "grid": [{"key": "speed_kmh", "values": [250.0, 300.0]}]}
    out = tmp_path / "speeds.zarr"
    study.run(spec, out, workers=0, progress=False)
    ds = study.open(out)
    report = study.reports.en50318_report(out)
    cell = ds.sel(speed_kmh=300.0)
    measured = {
        "mean": float(cell["mean"]),
        "std": float(cell["std"]),
        "stat_max": float(cell["mean_plus_3sigma"]),
        "stat_min": float(cell["mean_minus_3sigma"]),
        "max": float(cell["max"]),
        "min": float(cell["min"]),
        "uplift": 1e3 * float(cell["uplift"]),
        "contact_loss": 100.0 * float(cell["contact_loss"]),
    }
    assert [r for r in report.rows if r.speed_kmh == 300.0] == compare(measured, 300.0)
    assert {r.speed_kmh for r in report.rows} == {250.0, 300.0}
    assert report.section is None and report.lowpass_hz == 20.0
    with pytest.raises(ValueError, match="only axis is speed_kmh"):
        study.reports.en50318_report(study.open(tmp_path / "speeds.zarr").expand_dims("x"))


@pytest.mark.core
def test_validate_en50318_through_the_engine_gives_the_same_table(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # Reference: pantors.validate_en50318 on the same (short) cases; the rows must be equal.
    from pantors.cli import main
    from pantors.study.reports import validate_en50318_study

    overrides = {"duration": 0.3, "wire.element_length": 1.0}
    direct = pantors.validate_en50318([250, 300], scenario="paper2013", overrides=overrides)
    engine = validate_en50318_study(
        tmp_path / "v.zarr",
        [250, 300],
        scenario="paper2013",
        overrides=overrides,
        workers=0,
        progress=False,
    )
    assert engine.rows == direct.rows and engine.section == direct.section
    argv = [
        "validate",
        "en50318",
        "--scenario",
        "paper2013",
        "--set",
        "duration=0.3",
        "--set",
        "wire.element_length=1.0",
        "--store",
        str(tmp_path / "v.zarr"),
        "--workers",
        "0",
        "--out",
        str(tmp_path / "table"),
    ]
    assert main(argv) == 1  # the paper's line is not the EN 50318 line: values FAIL
    printed = capsys.readouterr().out
    assert direct.to_markdown() in printed
    assert (tmp_path / "table" / "table.md").read_text() == direct.to_markdown()
    # --out alone keeps the cases in OUT/cases.zarr; the same command again (the tables
    # replaced with --overwrite) finds both cases done and runs none.
    argv = [*argv[:8], "--workers", "0", "--no-progress", "--out", str(tmp_path / "o")]
    assert main(argv) == 1
    assert "2 case(s) run, 0 finished before" in capsys.readouterr().out
    assert study.is_store(tmp_path / "o" / "cases.zarr")
    assert main([*argv, "--overwrite"]) == 1
    printed = capsys.readouterr().out
    assert "0 case(s) run, 2 finished before" in printed and direct.to_markdown() in printed


def test_ctrl_c_during_a_store_write_is_delivered_after_it() -> None:
    from pantors.study.store import deferred_interrupt

    steps = []

    def write() -> None:
        with deferred_interrupt():
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.05)  # the signal arrives here, inside the write
            steps.append("written")

    with pytest.raises(KeyboardInterrupt):
        write()
    assert steps == ["written"]
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
