"""The paper's study: speeds 100-400 km/h with and without vibration-cancellation control.

:func:`run_study` runs every (speed, control) case of Abdullah et al. (2013) through the
study engine (:func:`pantors.study.run`: a local process pool with one process per core by
default, this process with ``workers=0``, or a Dask cluster with ``client``), which
evaluates each one with :mod:`pantors.metrics` and keeps it in the study store
``cases.zarr`` of the output folder, and writes into the output folder:

* ``contact_force_300kmh.png``, ``contact_force_350kmh.png``, ``contact_force_400kmh.png``:
  f1V and f1VC against position with the 54 N line (the paper's Figs. 6-8), the run-in and
  run-out zones shaded and end spikes clipped and marked;
* ``cost_function.png``: CF per speed for both controls (Fig. 9): eq. (2) as bars, its
  spread over the sampling phases as whiskers, the full-resolution CF as diamonds;
* ``contact_loss.png``: the contact-loss ratio per speed (Fig. 10);
* ``results.csv`` and ``results.md``: one row per case (input, speed, control, CF three
  ways, contact-loss ratio, mean, standard deviation, max and min of the contact force,
  ...), and one VC-against-none table per body input;
* ``study.json``: the settings, the resolved configuration and every row.

The figures of the second and further inputs carry its name (``cost_function_stress.png``).

**Body inputs.** The study runs with each of ``inputs``: ``"default"``, the preset's own
body vibration, and ``"stress"``, the stress input :data:`STRESS_INPUT` (a random sine of
constant 3 mm amplitude, 0.5-16 Hz: 0.003 m (2 pi 16 Hz)^2 = 30 m/s^2 at 16 Hz, about 3 g at
the roof, far above what car bodies of high-speed trains see). When both resolve to the
same configuration (the paper preset before it got a realistic default), the cases run once
and the default rows say so.

**Cost function.** Each case reports eq. (2) of the paper (0.02 s samples from the start of
the section), its minimum and maximum over the 20 phases of its sampling grid, and the CF on
every output sample (:func:`pantors.metrics.cost_function_full`), which does not depend on a
sampling phase. The VC-against-none table gives the change by each, with the range of the
eq. (2) change over the phases.

**Section and end zones.** The paper's 2-span line is evaluated over the whole run; its
run-in and run-out zones (:func:`pantors.sections.end_zones`) are written beside the table,
with the share of the full-resolution CF that falls in them.

**Store, resume and overwrite.** ``OUT/cases.zarr`` is a study store
(:mod:`pantors.study.store`; axes ``speed_kmh``, ``input``, ``control``; the contact force
and position of every case as series, for the figures). The tables and figures are made
from it at the end. An interrupted study (Ctrl-C) keeps its finished cases there, and the
same call (the same command) again computes only the rest: no ``overwrite`` is needed, as
the tables were not written yet. The tables, figures and study.json of a finished study
are replaced only with ``overwrite``; that reuses the store of the same study (same
configurations, same pantors version: same results) and replaces a store of a study with
other settings, which is an error without it.

``pantors paper --out DIR`` is the command-line entry point.
"""

from __future__ import annotations

import csv
import json
import math
import os
import shutil
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from . import _io, _native
from .config import _value_text
from .errors import ConfigError, OutputFileError
from .metrics import Section
from .result import CaseResult
from .sections import end_zones
from .simulation import build_config

if TYPE_CHECKING:
    from .study import Case, StudyRun

__all__ = [
    "DEFAULT_CONTROLS",
    "DEFAULT_INPUTS",
    "DEFAULT_SPEEDS",
    "FIGURE_SPEEDS",
    "INPUTS",
    "STORE_NAME",
    "STRESS_INPUT",
    "Study",
    "run_study",
]

#: The paper's speeds, km/h.
DEFAULT_SPEEDS: tuple[float, ...] = (100.0, 150.0, 200.0, 250.0, 300.0, 350.0, 400.0)
#: Passive (f1V) and vibration cancellation (f1VC).
DEFAULT_CONTROLS: tuple[str, ...] = ("none", "vc")
#: Speeds of the paper's Figs. 6-8.
FIGURE_SPEEDS: tuple[float, ...] = (300.0, 350.0, 400.0)
#: The stress input: the random sine of the original study, 3 mm at 0.5-16 Hz (30 m/s^2 at
#: 16 Hz, about 3 g at the roof). A stress test, not a realistic car-body motion.
STRESS_INPUT: dict[str, Any] = {
    "body_vibration.kind": "random_sine",
    "body_vibration.amplitude": 0.003,
    "body_vibration.f_min": 0.5,
    "body_vibration.f_max": 16.0,
    "body_vibration.hold_time": 0.2,
    "body_vibration.seed": 1,
}
#: Body inputs of the study: name -> overrides applied after the user's overrides.
INPUTS: dict[str, dict[str, Any]] = {"default": {}, "stress": STRESS_INPUT}
#: Labels of the inputs in the tables.
INPUT_LABELS: dict[str, str] = {
    "default": "the preset's body vibration",
    "stress": "stress input: random sine, 3 mm, 0.5-16 Hz (about 3 g at 16 Hz)",
}
#: The inputs run by default.
DEFAULT_INPUTS: tuple[str, ...] = ("default", "stress")

#: Columns of results.csv, with their meaning.
COLUMNS: dict[str, str] = {
    "input": "body input: default (the preset's) or stress (3 mm random sine)",
    "speed_kmh": "train speed, km/h",
    "control": "none (f1V) or vc (f1VC)",
    "cf_Nm": "cost function CF of eq. (2), 0.02 s samples from the section start, N m",
    "cf_phase_min_Nm": "smallest eq. (2) CF over the phases of its sampling grid, N m",
    "cf_phase_max_Nm": "largest eq. (2) CF over the phases of its sampling grid, N m",
    "cf_full_Nm": "CF on every output sample (independent of a sampling phase), N m",
    "cf_full_end_zones_percent": "share of the full-resolution CF in the run-in and run-out "
    "zones, %",
    "aliasing": "yes when the eq. (2) sampling strobes the holders (AliasingWarning)",
    "contact_loss_percent": "share of the evaluated time with zero contact force, %",
    "mean_N": "mean contact force (low-pass filtered), N",
    "std_N": "standard deviation of the contact force (low-pass filtered), N",
    "max_N": "maximum contact force (low-pass filtered), N",
    "min_N": "minimum contact force (low-pass filtered), N",
    "mean_plus_3sigma_N": "mean + 3 standard deviations, N",
    "mean_minus_3sigma_N": "mean - 3 standard deviations, N",
    "max_support_uplift_mm": "maximum wire uplift at a support, mm",
    "wall_time_s": "wall-clock time of the run, s",
    "steps": "time steps",
    "newton_iterations": "Newton iterations in all",
    "warnings": "warnings of the run",
    "error": "the error, when the case failed",
}


#: The study store inside the output folder: every case's metrics, record and series.
STORE_NAME = "cases.zarr"
#: The time series kept for every case (for the contact-force figures).
CHANNELS: tuple[str, ...] = ("contact_force", "contact_position")


@dataclass
class Study:
    """What :func:`run_study` produced.

    Attributes:
        out: the output folder.
        rows: one row per (input, speed, control), with the columns of ``results.csv``
            (and ``cf_phase_values``, eq. (2) at each sampling phase).
        files: the tables, figures and study.json written.
        wall_time: wall time of this call, s.
        store: the study store of the cases (``out / "cases.zarr"``).
        study_run: what the study engine did in this call (``computed``: cases run now,
            ``skipped``: cases found finished in the store), or None.
    """

    out: Path
    rows: list[dict[str, Any]]
    files: list[Path] = field(default_factory=list)
    wall_time: float = 0.0
    store: Path | None = None
    study_run: StudyRun | None = None

    @property
    def failed(self) -> list[dict[str, Any]]:
        """Rows of the cases that raised an error."""
        return [row for row in self.rows if row.get("error")]


def _row(
    speed: float, control: str, record: Mapping[str, Any], input_name: str = "default"
) -> dict[str, Any]:
    """The row of one finished case, from its record in the study store."""
    m = record["metrics"]
    uplift = m["uplift"]
    stats = record.get("stats") or {}
    in_zones = m.get("cf_full_end_zones")
    # The share of the full-resolution CF in the end zones, for a whole-run evaluation.
    share = (
        100.0 * in_zones / m["cf_full"]
        if record.get("section") is None and in_zones is not None and m["cf_full"]
        else None
    )
    return {
        "input": input_name,
        "speed_kmh": speed,
        "control": control,
        "cf_Nm": m["cf"],
        "cf_phase_min_Nm": m["cf_phase_min"],
        "cf_phase_max_Nm": m["cf_phase_max"],
        "cf_full_Nm": m["cf_full"],
        "cf_full_end_zones_percent": share,
        "aliasing": "yes" if record.get("aliasing") else "no",
        "cf_phase_values": list(record.get("cf_phase_values") or []),
        "contact_loss_percent": 100.0 * m["contact_loss"],
        "mean_N": m["mean"],
        "std_N": m["std"],
        "max_N": m["max"],
        "min_N": m["min"],
        "mean_plus_3sigma_N": m["mean_plus_3sigma"],
        "mean_minus_3sigma_N": m["mean_minus_3sigma"],
        "max_support_uplift_mm": None if uplift is None else 1e3 * uplift,
        "wall_time_s": record.get("run_wall_time"),
        "steps": stats.get("steps"),
        "newton_iterations": stats.get("newton_iterations"),
        "warnings": "; ".join(record.get("warnings") or []),
        "error": "",
    }


def _failed_row(
    speed: float, control: str, error: str, input_name: str = "default"
) -> dict[str, Any]:
    row: dict[str, Any] = dict.fromkeys(COLUMNS)
    row.update(input=input_name, speed_kmh=speed, control=control, warnings="")
    row["error"] = error
    return row


def _overrides_for(overrides: Mapping[str, Any] | None, input_name: str) -> dict[str, Any]:
    if input_name not in INPUTS:
        known = ", ".join(map(repr, INPUTS))
        raise ConfigError(
            f"unknown body input {input_name!r}; the study knows {known}",
            "inputs",
            _value_text(input_name),
            f"one of {known}",
        )
    return {**dict(overrides or {}), **INPUTS[input_name]}


def _spec(
    speeds: Sequence[float],
    controls: Sequence[str],
    inputs: Sequence[str],
    scenario: str | os.PathLike[str] | Mapping[str, Any] | None,
    overrides: Mapping[str, Any] | None,
    section: Section,
    f_nominal: float,
    sample_interval: float,
    lowpass_hz: float | None,
) -> dict[str, Any]:
    """The study specification (:mod:`pantors.study.spec`) of :func:`run_study`.

    Axes ``speed_kmh``, ``input`` (each input's overrides) and ``control``. The user's
    overrides go into the base, except those of ``control``, which go with each control
    (as :func:`pantors.build_config` applies the overrides after the control).
    """
    from .study.spec import _flatten

    flat = _flatten("", dict(overrides or {}), {})
    is_control = [k for k in flat if k == "control" or k.startswith("control.")]
    control_set = {k: flat[k] for k in is_control}
    base = {k: v for k, v in flat.items() if k not in control_set}
    if scenario is None:
        base_scenario: Any = {}
    elif isinstance(scenario, Mapping):
        base_scenario = dict(scenario)
    else:
        base_scenario = os.fspath(scenario)
    metrics: dict[str, Any] = {
        "f_nominal": float(f_nominal),
        "sample_interval": float(sample_interval),
        "lowpass_hz": lowpass_hz,
    }
    if section is not None:
        metrics["section"] = [float(x) for x in section]
    return {
        "name": "Abdullah et al. (2013): pantors paper",
        "base": {"scenario": base_scenario, "overrides": base},
        "metrics": metrics,
        "grid": [
            {"key": "speed_kmh", "values": list(speeds)},
            {"axis": "input", "cases": [{"label": n, "set": INPUTS[n]} for n in inputs]},
            {
                "axis": "control",
                "cases": [
                    {"label": c, "set": {"control.kind": c, **control_set}} for c in controls
                ],
            },
        ],
        "channels": list(CHANNELS),
    }


def _prepare_store(store: Path, fingerprint: str, *, overwrite: bool) -> None:
    """Check the study store before any case runs: resume the same study's, replace
    another study's only with ``overwrite``, never follow a symlink."""
    from .study.errors import StudyStoreError
    from .study.store import store_fingerprint

    if store.is_symlink():
        raise OutputFileError(
            f"cannot use {str(store)!r} as the study store: it is a symlink (pantors does "
            "not write through symlinks); remove it",
            str(store),
            "a folder that is not a symlink",
        )
    found = store_fingerprint(store) if store.is_dir() else None
    if found is None or found == fingerprint:
        return  # new, or the same study's store: resumed (another path: the engine says)
    if not overwrite:
        raise StudyStoreError(
            f"{str(store)!r} holds the cases of a study with other settings (speeds, "
            "controls, inputs, scenario, overrides, metric settings or pantors version): "
            "pass --overwrite (overwrite=True) to replace it, or choose another folder",
            "out",
            str(store),
            "the store of the same study, or overwrite",
        )
    shutil.rmtree(store)


def run_study(
    out: str | os.PathLike[str],
    *,
    speeds: Sequence[float] = DEFAULT_SPEEDS,
    controls: Sequence[str] = DEFAULT_CONTROLS,
    workers: int | None = None,
    client: Any = None,
    scenario: str | os.PathLike[str] | Mapping[str, Any] | None = "paper2013",
    overrides: Mapping[str, Any] | None = None,
    section: Section = None,
    f_nominal: float = 54.0,
    sample_interval: float = 0.02,
    lowpass_hz: float | None = 20.0,
    figure_speeds: Sequence[float] = FIGURE_SPEEDS,
    progress: bool = True,
    on_case: Callable[[Case, dict[str, Any]], None] | None = None,
    overwrite: bool = False,
    inputs: Sequence[str] = DEFAULT_INPUTS,
    retry_failed: bool = False,
) -> Study:
    """Run the study through the study engine and write its figures and tables into ``out``.

    The cases run in :func:`pantors.study.run` into the study store ``out/cases.zarr``
    (one case per speed, input and control; inputs that resolve to the same
    configuration run once). The tables and figures are made from that store.

    **Resume and overwrite.** An interrupted call (Ctrl-C) leaves the finished cases in
    the store; the same call again skips them and computes only the rest (no
    ``overwrite`` needed: the tables are written only at the end). The tables, figures
    and study.json of a finished study are not replaced without ``overwrite``. With
    ``overwrite``, a store of the same study is reused as it is (its cases are not
    computed again: same configuration and pantors version, same result); a store left
    by a study with other settings is replaced. Without ``overwrite``, such a store is
    an error.

    Args:
        out: output folder (created if needed).
        speeds: speeds, km/h.
        controls: controls, names as accepted by :func:`pantors.run_case` (``"none"``,
            ``"vc"``).
        workers: processes of the engine's local pool; default one per core; 0 runs the
            cases one after the other in this process. Ignored with ``client``.
        client: a ``dask.distributed.Client``: run the cases on its cluster (the engine
            does not close it).
        scenario, overrides: as for :func:`pantors.run_case`, applied to every case.
        section: ``(x_from, x_to)`` evaluated by the metrics; None: the default section
            (the whole run on the paper's 2-span line).
        f_nominal, sample_interval: the CF settings (54 N, 0.02 s as in the paper).
        lowpass_hz: filter of the statistics (not of CF nor of the contact loss).
        figure_speeds: speeds that get a contact-force figure (those that were run; the
            highest speed run when none of them was).
        progress: show the engine's progress bar on stderr.
        on_case: called in this process with each case (:class:`pantors.study.Case`) and
            its record after it is stored (:func:`pantors.study.run`).
        overwrite: replace the tables and figures of an earlier study in ``out`` (see
            above); without it existing ones are an error, raised before any case runs.
        inputs: body inputs, names of :data:`INPUTS` (``"default"``, ``"stress"``); the
            overrides of an input are applied after ``overrides``.
        retry_failed: run again the cases that failed in an earlier call (by default a
            failed case in the store counts as finished, as in :func:`pantors.study.run`).

    Returns:
        The rows, the files written, the store and the engine's counts. Failed cases
        appear as rows with an ``error``; the others are still evaluated and plotted.

    Raises:
        ConfigError: before any case runs, when the scenario or an override is invalid.
        OutputFileError: before any case runs, when ``out`` is a file or holds files of
            an earlier study (a symlink among them included) and ``overwrite`` is False,
            or when ``out/cases.zarr`` is a symlink.
        StudyStoreError: (a ConfigError) before any case runs, when ``out/cases.zarr``
            is the store of a study with other settings and ``overwrite`` is False, or
            is not a study store.
        ConfigError: (also a ValueError) no speed, control or input, an unknown input
            name, or ``workers`` not an integer >= 0; raised before any case runs.
        KeyboardInterrupt: on Ctrl-C, after the finished cases are stored; call again
            with the same arguments to compute the rest.
    """
    from .study import case_records, case_result, load_spec
    from .study import run as run_engine
    from .study.engine import check_workers

    check_workers(workers)
    out = Path(out)
    speeds = list(dict.fromkeys(float(s) for s in speeds))
    controls = list(dict.fromkeys(controls))
    inputs = list(dict.fromkeys(inputs))
    for name, given in (("speeds", speeds), ("controls", controls), ("inputs", inputs)):
        if not given:
            raise ConfigError(
                f"{name} = [] is invalid: the study needs at least one speed, one control "
                "and one input",
                name,
                "[]",
                f"at least one of the {name}",
            )
    # Validate every case before starting any: a typo fails at once, not after minutes.
    configs = {
        (name, speed, control): build_config(
            speed, control, scenario=scenario, overrides=_overrides_for(overrides, name)
        )
        for name in inputs
        for speed in speeds
        for control in controls
    }
    for control in controls:
        if not isinstance(control, str):
            raise ConfigError(
                f"controls: {_value_text(control)} is not a control name; the study takes "
                "names such as 'none' and 'vc'",
                "controls",
                _value_text(control),
                "control names ('none', 'vc')",
            )
    spec = load_spec(
        _spec(
            speeds,
            controls,
            inputs,
            scenario,
            overrides,
            section,
            f_nominal,
            sample_interval,
            lowpass_hz,
        )
    )
    cases = {
        (c.coords["input"], c.coords["speed_kmh"], c.coords["control"]): c for c in spec.cases()
    }
    for key, config in configs.items():
        if cases[key].config != config:
            raise ConfigError(
                f"the study engine resolves the case {key[0]} {key[1]:g} km/h {key[2]} "
                "differently from pantors.build_config with these overrides: "
                f"{_value_text(dict(overrides or {}))}",
                "overrides",
                _value_text(dict(overrides or {})),
                "overrides that resolve the same in both (report this as a bug)",
            )
    # Inputs that resolve to the same configurations run once (``same_as``).
    same_as: dict[str, str] = {}
    for i, name in enumerate(inputs):
        for other in inputs[:i]:
            if other not in same_as and all(
                cases[name, s, c].hash == cases[other, s, c].hash for s in speeds for c in controls
            ):
                same_as[name] = other
                break
    _native.core("run_case_json")  # fail early when the extension is not built
    plotted = [s for s in speeds if any(math.isclose(s, f) for f in figure_speeds)]
    if not plotted:
        plotted = [max(speeds)]
    # Every file the study may write, checked before any case runs (issue 15).
    names = [*_TABLE_FILES, "study.json"]
    for n in inputs:
        suffix = _input_suffix(n, inputs)
        names += [_figure_name(s, suffix) for s in plotted]
        names += [f"{stem}{suffix}.png" for stem in _METRIC_FIGURES]
    _io.plan_in_folder(out, names, overwrite=overwrite)
    store = out / STORE_NAME
    _prepare_store(store, spec.fingerprint(), overwrite=overwrite)
    out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    report = run_engine(
        spec,
        store,
        client=client,
        workers=workers,
        progress=progress,
        retry_failed=retry_failed,
        on_case=on_case,
        label="pantors paper",
    )
    records = case_records(store)
    rows: dict[tuple[str, float, str], dict[str, Any]] = {}
    kept: dict[tuple[str, float, str], CaseResult] = {}
    for (name, speed, control), case in cases.items():
        record = records[case.hash]
        if record.get("status") != "done":
            rows[name, speed, control] = _failed_row(speed, control, record["error"], name)
            continue
        rows[name, speed, control] = _row(speed, control, record, name)
        if speed in plotted:
            kept[name, speed, control] = case_result(store, case.hash)
    ordered = [rows[n, s, c] for n in inputs for s in speeds for c in controls]
    study = Study(
        out, ordered, wall_time=time.perf_counter() - start, store=store, study_run=report
    )
    zones = None
    for key in sorted(kept):
        zones = end_zones(kept[key])
        if zones is not None:
            break
    settings = {
        "scenario": _label(scenario),
        "overrides": dict(overrides or {}),
        "section": None if section is None else [float(x) for x in section],
        "f_nominal": f_nominal,
        "sample_interval": sample_interval,
        "lowpass_hz": lowpass_hz,
        "workers": workers if workers is not None else os.cpu_count() or 1,
        "executor": report.executor,
        "store": STORE_NAME,
        "inputs": {n: {"overrides": INPUTS[n], "same_as": same_as.get(n)} for n in inputs},
        "end_zones": None if zones is None else zones.as_dict(),
    }
    study.files += _write_tables(study, settings, speeds, controls, inputs, overwrite=overwrite)
    for n in inputs:
        suffix = _input_suffix(n, inputs)
        input_kept = {(s, c): r for (name, s, c), r in kept.items() if name == n}
        input_rows = [r for r in ordered if r["input"] == n]
        study.files += _write_figures(
            out,
            input_kept,
            input_rows,
            speeds,
            controls,
            plotted,
            settings,
            suffix,
            n,
            overwrite=overwrite,
        )
    config = configs[inputs[0], speeds[0], controls[0]]
    meta = {"settings": settings, "wall_time": study.wall_time, "config": config, "rows": ordered}
    text = json.dumps(meta, indent=1, default=str)
    study.files.append(_io.write_text(out / "study.json", text, overwrite=overwrite))
    return study


#: The tables and the per-input metric figures (stems) that every study writes.
_TABLE_FILES: tuple[str, ...] = ("results.csv", "results.md")
_METRIC_FIGURES: tuple[str, ...] = ("cost_function", "contact_loss")


def _input_suffix(name: str, inputs: Sequence[str]) -> str:
    return "" if name == inputs[0] else f"_{name}"


def _figure_name(speed: float, suffix: str = "") -> str:
    return f"contact_force_{speed:g}kmh{suffix}.png"


def _label(scenario: Any) -> str:
    if scenario is None or isinstance(scenario, Mapping):
        return "(mapping)" if scenario is not None else "(defaults)"
    return os.fspath(scenario)


def _fmt(value: Any, digits: int) -> str:
    if value is None or value == "":
        return "-"
    if isinstance(value, float):
        return f"{value:.{digits}f}"
    return str(value)


def _change(a: float | None, b: float | None) -> float:
    if a is None or b is None or not a:
        return math.nan
    return 100.0 * (b - a) / a


def _markdown(
    study: Study,
    settings: Mapping[str, Any],
    speeds: list[float],
    controls: list[str],
    inputs: list[str],
) -> list[str]:
    """The lines of results.md."""
    section = settings["section"]
    where = "the whole run" if section is None else f"{section[0]:g}-{section[1]:g} m"
    lines = [
        "# pantors: the study of Abdullah et al. (2013)",
        "",
        f"Scenario `{settings['scenario']}`"
        + (
            ", overrides " + ", ".join(f"`{k} = {v!r}`" for k, v in settings["overrides"].items())
            if settings["overrides"]
            else ""
        )
        + f". Evaluated section: {where}. CF: |f - {settings['f_nominal']:g} N| over distance, "
        f"three ways: eq. (2) of the paper (samples every {settings['sample_interval']:g} s "
        "from the section start, trapezoidal area), the range of eq. (2) over the phases of "
        "its sampling grid (min-max), and on every output sample (full resolution: no "
        "sampling phase, the figure to compare by). Contact loss: share of the evaluated "
        "time with zero contact force. Mean, std, max and min: contact force low-pass "
        "filtered at "
        + (
            f"{settings['lowpass_hz']:g} Hz (zero-phase 4th-order Butterworth)."
            if settings["lowpass_hz"] is not None
            else "no filter (raw force)."
        ),
    ]
    zones = settings.get("end_zones")
    if zones is not None and section is None:
        parts = [
            f"{name} {z[0]:g}-{z[1]:g} m"
            for name, z in (("run-in", zones["run_in"]), ("run-out", zones["run_out"]))
            if z is not None
        ]
        lines += [
            "",
            f"End zones ({zones['rule']}): {', '.join(parts)}; they are included in the "
            "evaluation, as in the paper; the column 'in zones' gives the share of the "
            "full-resolution CF that falls in them.",
        ]
    by_key = {(r["input"], r["speed_kmh"], r["control"]): r for r in study.rows}
    for name in inputs:
        same = settings["inputs"][name]["same_as"]
        label = INPUT_LABELS.get(name, name)
        lines += ["", f"## Body input `{name}`: {label}", ""]
        if same is not None:
            lines += [
                f"Resolves to the same configuration as `{same}`: the same runs, the same "
                f"tables as for `{same}` (results.csv repeats its rows under `{name}`).",
            ]
            continue
        lines += [
            "| speed (km/h) | control | CF eq. (2) (N m) | eq. (2) phases min-max (N m) "
            "| CF full (N m) | in zones (%) | contact loss (%) | mean (N) | std (N) "
            "| max (N) | min (N) |",
            "| ---: | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
        ]
        for speed in speeds:
            for control in controls:
                row = by_key[name, speed, control]
                if row.get("error"):
                    lines.append(f"| {speed:g} | {control} | failed: {row['error']} |")
                    continue
                mark = " (aliased)" if row.get("aliasing") == "yes" else ""
                lines.append(
                    f"| {speed:g} | {control} | {_fmt(row['cf_Nm'], 1)}{mark} "
                    f"| {_fmt(row['cf_phase_min_Nm'], 1)}-{_fmt(row['cf_phase_max_Nm'], 1)} "
                    f"| {_fmt(row['cf_full_Nm'], 1)} "
                    f"| {_fmt(row.get('cf_full_end_zones_percent'), 1)} "
                    f"| {_fmt(row['contact_loss_percent'], 2)} | {_fmt(row['mean_N'], 1)} "
                    f"| {_fmt(row['std_N'], 2)} | {_fmt(row['max_N'], 1)} "
                    f"| {_fmt(row['min_N'], 1)} |"
                )
        if "none" in controls and "vc" in controls:
            lines += [
                "",
                f"VC against no control, input `{name}` (negative change: VC is better; "
                "'eq. (2) over phases': the change when both runs are sampled at the same "
                "phase, smallest to largest):",
                "",
                "| speed (km/h) | CF eq. (2) change (%) | eq. (2) over phases (%) "
                "| CF full none (N m) | CF full vc (N m) | CF full change (%) "
                "| loss none (%) | loss vc (%) |",
                "| ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
            ]
            for speed in speeds:
                a, b = by_key[name, speed, "none"], by_key[name, speed, "vc"]
                if a.get("error") or b.get("error"):
                    lines.append(f"| {speed:g} | failed | | | | | | |")
                    continue
                pa, pb = a.get("cf_phase_values") or [], b.get("cf_phase_values") or []
                per_phase = [_change(x, y) for x, y in zip(pa, pb, strict=False)]
                per_phase = [c for c in per_phase if math.isfinite(c)]
                phase_text = f"{min(per_phase):+.1f} to {max(per_phase):+.1f}" if per_phase else "-"
                lines.append(
                    f"| {speed:g} | {_change(a['cf_Nm'], b['cf_Nm']):+.1f} | {phase_text} "
                    f"| {a['cf_full_Nm']:.1f} | {b['cf_full_Nm']:.1f} "
                    f"| {_change(a['cf_full_Nm'], b['cf_full_Nm']):+.1f} "
                    f"| {a['contact_loss_percent']:.2f} | {b['contact_loss_percent']:.2f} |"
                )
    aliased = sorted(
        {r["speed_kmh"] for r in study.rows if r.get("aliasing") == "yes" and not r.get("error")}
    )
    if aliased:
        lines += [
            "",
            "(aliased): at "
            + ", ".join(f"{s:g}" for s in aliased)
            + " km/h the eq. (2) sampling strobes the holders (AliasingWarning): its samples "
            "fall on a few fixed positions relative to the holders, so its value depends on "
            "the phase of the sampling grid; read the full-resolution CF.",
        ]
    warned = sorted({w for r in study.rows for w in str(r.get("warnings") or "").split("; ") if w})
    if warned:
        lines += ["", "Warnings:", ""] + [f"- {w}" for w in warned]
    return lines


def _write_tables(
    study: Study,
    settings: Mapping[str, Any],
    speeds: list[float],
    controls: list[str],
    inputs: list[str],
    *,
    overwrite: bool = False,
) -> list[Path]:
    csv_path = study.out / "results.csv"
    with (
        _io.written(csv_path, overwrite=overwrite) as tmp,
        tmp.open("w", newline="", encoding="utf-8") as handle,
    ):
        writer = csv.DictWriter(handle, fieldnames=list(COLUMNS), lineterminator="\n")
        writer.writeheader()
        for row in study.rows:
            writer.writerow({k: ("" if row.get(k) is None else row[k]) for k in COLUMNS})

    lines = _markdown(study, settings, speeds, controls, inputs)
    md_path = study.out / "results.md"
    _io.write_text(md_path, "\n".join(lines) + "\n", overwrite=overwrite)
    return [csv_path, md_path]


def _write_figures(
    out: Path,
    kept: Mapping[tuple[float, str], CaseResult],
    rows: list[dict[str, Any]],
    speeds: list[float],
    controls: list[str],
    plotted: list[float],
    settings: Mapping[str, Any],
    suffix: str = "",
    input_name: str = "default",
    *,
    overwrite: bool = False,
) -> list[Path]:
    from .plotting import plot_contact_forces, plot_metric_by_speed

    files: list[Path] = []
    title_input = "" if not suffix else f", {input_name} input"
    for speed in plotted:
        results = [kept[speed, c] for c in controls if (speed, c) in kept]
        if results:
            path = out / _figure_name(speed, suffix)
            with _io.written(path, overwrite=overwrite) as tmp:
                plot_contact_forces(
                    results,
                    f_nominal=settings["f_nominal"],
                    path=tmp,
                    title=f"Contact force at v = {speed:g} km/h{title_input}",
                )
            files.append(path)
    by_key = {(r["speed_kmh"], r["control"]): r for r in rows}

    def series(column: str) -> dict[str, list[float]]:
        return {
            c: [
                math.nan if by_key[s, c].get(column) is None else float(by_key[s, c][column])
                for s in speeds
            ]
            for c in controls
        }

    lo, hi = series("cf_phase_min_Nm"), series("cf_phase_max_Nm")
    note = (
        f"bars: eq. (2), {settings['sample_interval']:g} s samples; whiskers: over its "
        f"sampling phases; diamonds: full resolution; f1N = {settings['f_nominal']:g} N; "
        + ("whole run" if settings["section"] is None else f"{settings['section']} m")
    )
    path = out / f"cost_function{suffix}.png"
    with _io.written(path, overwrite=overwrite) as tmp:
        plot_metric_by_speed(
            speeds,
            series("cf_Nm"),
            ylabel="CF (N m)",
            title=f"Cost function per speed (cf. Fig. 9){title_input}",
            path=tmp,
            note=note,
            ranges={c: list(zip(lo[c], hi[c], strict=True)) for c in controls},
            markers=series("cf_full_Nm"),
            range_label="eq. (2) over its sampling phases",
            marker_label="full resolution",
        )
    files.append(path)
    path = out / f"contact_loss{suffix}.png"
    with _io.written(path, overwrite=overwrite) as tmp:
        plot_metric_by_speed(
            speeds,
            series("contact_loss_percent"),
            ylabel="contact-loss ratio (%)",
            title=f"Contact-loss ratio per speed (cf. Fig. 10){title_input}",
            path=tmp,
            note="share of the evaluated time with zero contact force",
        )
    files.append(path)
    return files
