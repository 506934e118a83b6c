"""The EN 50318:2002 reference case: run it, evaluate it, compare with the standard's ranges.

:func:`validate_en50318` runs the preset ``en50318`` (a simple catenary of 10 spans of 60 m
and the two-mass reference pantograph; the sources of every input are written in
``pantors/presets/en50318.toml`` and ``docs/en50318.md``) at 250 and 300 km/h in parallel
threads, evaluates each run and returns a :class:`ValidationReport`: one row per speed and
quantity, with the measured value, the range of the standard and pass or fail.

How a run is evaluated (:func:`evaluate`):

* **Section.** :func:`analysis_section`: the two central spans of the line, 240-360 m for
  10 spans of 60 m. The text of EN 50318:2002 was not available to us; the two central
  spans keep the start and the end of the line out of the statistics, the purpose of the
  standard's analysis section (an assumption, see ``docs/en50318.md``).
* **Filter.** The contact force is low-pass filtered at 20 Hz before any statistic (the
  standard's 0-20 Hz band), with :func:`pantors.metrics.statistics`: a 4th-order
  Butterworth filter applied forward and backward (``scipy.signal.filtfilt``, zero phase,
  gain 1/2 at 20 Hz), on the whole record before the section is cut out.
* **Statistics** of the filtered force in the section: mean, standard deviation
  (population, ddof = 0), statistical maximum and minimum mean +/- 3 sigma, actual maximum
  and minimum.
* **Uplift**: the largest vertical displacement of the contact wire at the supports inside
  the section (``support_displacement`` channel), while the contact point is in the
  section; reported in mm.
* **Contact loss**: the share of the time in the section with zero (raw, unfiltered)
  contact force, in percent (:func:`pantors.metrics.contact_loss_ratio`).

Pass rule (:func:`compare`): ``low <= value <= high`` on the unrounded value, both ends
included; a quantity that could not be measured (no support in the section, a failed run)
fails.

The ranges (:data:`EN50318_RANGES`) are those of EN 50318:2002 as reproduced by Wang et al.
(IEEE Trans. Power Delivery, 2016, Table III) and quoted in pantors issue 5; the two agree
value for value.
"""

from __future__ import annotations

import csv
import math
import os
import sys
import time
from collections.abc import Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, ThreadPoolExecutor, wait
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from . import _io, _native
from .config import _real, _value_text, to_json
from .errors import ConfigError, PantorsError
from .metrics import Section, SignalLike, contact_loss_ratio, statistics
from .result import CaseResult
from .sections import central_spans
from .simulation import _scenario_label, build_config, run_case

__all__ = [
    "EN50318_LOWPASS_HZ",
    "EN50318_RANGES",
    "EN50318_SPEEDS",
    "QUANTITIES",
    "Quantity",
    "Range",
    "ValidationReport",
    "ValidationRow",
    "analysis_section",
    "compare",
    "evaluate",
    "validate_en50318",
]

#: Speeds at which EN 50318:2002 gives reference ranges, km/h.
EN50318_SPEEDS: tuple[float, ...] = (250.0, 300.0)
#: Upper end of the standard's 0-20 Hz evaluation band, Hz.
EN50318_LOWPASS_HZ = 20.0


@dataclass(frozen=True)
class Range:
    """A closed interval ``[low, high]`` of acceptable values."""

    low: float
    high: float

    def __post_init__(self) -> None:
        if not (math.isfinite(self.low) and math.isfinite(self.high)) or self.high < self.low:
            name = "low" if not math.isfinite(self.low) else "high"
            raise ConfigError(
                f"a range needs finite low <= high, got [{self.low}, {self.high}]",
                name,
                _value_text(getattr(self, name)),
                "a finite number" if name == "low" else f"a finite number >= low = {self.low}",
            )

    def contains(self, value: float | None) -> bool:
        """True when ``value`` is a number in the range, both ends included."""
        if value is None or not math.isfinite(value):
            return False
        return self.low <= value <= self.high

    def text(self) -> str:
        """The range as written in the standard's table: ``110-120``, ``-5 to 20``, ``0``."""
        if self.low == self.high:
            return f"{self.low:g}"
        if self.low < 0:
            return f"{self.low:g} to {self.high:g}"
        return f"{self.low:g}-{self.high:g}"


@dataclass(frozen=True)
class Quantity:
    """One line of the standard's table."""

    key: str
    label: str
    unit: str
    digits: int


#: The quantities of the EN 50318:2002 table, in its order.
QUANTITIES: tuple[Quantity, ...] = (
    Quantity("mean", "mean contact force", "N", 2),
    Quantity("std", "standard deviation", "N", 2),
    Quantity("stat_max", "statistical maximum, mean + 3 sigma", "N", 2),
    Quantity("stat_min", "statistical minimum, mean - 3 sigma", "N", 2),
    Quantity("max", "actual maximum", "N", 2),
    Quantity("min", "actual minimum", "N", 2),
    Quantity("uplift", "maximum uplift at a support", "mm", 2),
    Quantity("contact_loss", "contact loss", "%", 2),
)

#: EN 50318:2002 reference ranges by speed (km/h) and quantity, as reproduced by Y. Wang,
#: Z. Liu, X. Mu, K. Huang, H. Wang, S. Gao, "An Extended Habedank's Equation-Based EMTP
#: Model of Pantograph Arcing Considering Pantograph-Catenary Interactions and Train
#: Speeds", IEEE Trans. Power Delivery, 2016, Table III, and in pantors issue 5 (identical).
EN50318_RANGES: dict[float, dict[str, Range]] = {
    250.0: {
        "mean": Range(110.0, 120.0),
        "std": Range(26.0, 31.0),
        "stat_max": Range(190.0, 210.0),
        "stat_min": Range(20.0, 40.0),
        "max": Range(175.0, 210.0),
        "min": Range(50.0, 75.0),
        "uplift": Range(48.0, 55.0),
        "contact_loss": Range(0.0, 0.0),
    },
    300.0: {
        "mean": Range(110.0, 120.0),
        "std": Range(32.0, 40.0),
        "stat_max": Range(210.0, 230.0),
        "stat_min": Range(-5.0, 20.0),
        "max": Range(190.0, 225.0),
        "min": Range(30.0, 55.0),
        "uplift": Range(55.0, 65.0),
        "contact_loss": Range(0.0, 0.0),
    },
}


def _reference_speed(speed_kmh: float) -> float:
    x = _real(speed_kmh)
    for reference in EN50318_RANGES:
        if x is not None and math.isclose(x, reference, rel_tol=0.0, abs_tol=1e-9):
            return reference
    speeds = ", ".join(f"{s:g}" for s in EN50318_RANGES)
    text = _value_text(speed_kmh)
    raise ConfigError(
        f"EN 50318:2002 gives reference ranges at {speeds} km/h only, not at {text} km/h",
        "speeds",
        text,
        f"one of {speeds} (km/h)",
    )


# --------------------------------------------------------------------------------------
# Evaluation
# --------------------------------------------------------------------------------------


def analysis_section(config: Mapping[str, Any]) -> tuple[float, float]:
    """The analysis section of a resolved catenary configuration: its two central spans, m.

    For the reference line (10 spans of 60 m) it is 240-360 m: the default evaluation
    section of every line with more than 2 spans, :func:`pantors.sections.central_spans`.

    Raises:
        ConfigError: (also a ValueError) the line has fewer than 2 spans, or is not a
            catenary or trolley wire.
    """
    return central_spans(config)


def evaluate(
    data: SignalLike,
    section: Section,
    *,
    lowpass_hz: float | None = EN50318_LOWPASS_HZ,
) -> dict[str, float | None]:
    """The quantities of the EN 50318 table for one run (see the module docstring).

    Args:
        data: a CaseResult, or a mapping of arrays (``time``, ``contact_force``,
            ``speed_kmh`` or ``contact_position``, and for the uplift
            ``support_displacement`` and ``support_positions``), as
            :mod:`pantors.metrics` takes them.
        section: ``(x_from, x_to)`` in metres.
        lowpass_hz: the low-pass cut-off of the force statistics (None: raw force).

    Returns:
        ``{quantity key: value}`` in the units of :data:`QUANTITIES` (N, mm, %); the
        uplift is None when the data has no support in the section.
    """
    stats = statistics(data, section=section, lowpass_hz=lowpass_hz)
    uplift = stats.max_support_uplift
    return {
        "mean": stats.mean,
        "std": stats.std,
        "stat_max": stats.mean_plus_3sigma,
        "stat_min": stats.mean_minus_3sigma,
        "max": stats.max,
        "min": stats.min,
        "uplift": None if uplift is None else 1e3 * uplift,
        "contact_loss": 100.0 * contact_loss_ratio(data, section=section),
    }


@dataclass(frozen=True)
class ValidationRow:
    """One speed and quantity: the measured value against the standard's range."""

    speed_kmh: float
    quantity: str
    label: str
    unit: str
    value: float | None
    low: float
    high: float
    passed: bool
    note: str = ""

    def as_dict(self) -> dict[str, Any]:
        """The row as a plain dictionary."""
        return asdict(self)


def compare(
    measured: Mapping[str, float | None], speed_kmh: float, note: str = ""
) -> list[ValidationRow]:
    """Rows of the table for one speed: each measured quantity against its range.

    A quantity missing from ``measured`` (or None, or NaN) fails with the note "not
    measured" (or ``note`` when given, e.g. the error of a failed run).

    Raises:
        ConfigError: (also a ValueError) the speed is not one at which the standard gives
            ranges.
    """
    reference = _reference_speed(speed_kmh)
    ranges = EN50318_RANGES[reference]
    rows = []
    for q in QUANTITIES:
        value = measured.get(q.key)
        value = None if value is None or not math.isfinite(float(value)) else float(value)
        rng = ranges[q.key]
        row_note = "" if value is not None else (note or "not measured")
        rows.append(
            ValidationRow(
                speed_kmh=reference,
                quantity=q.key,
                label=q.label,
                unit=q.unit,
                value=value,
                low=rng.low,
                high=rng.high,
                passed=rng.contains(value),
                note=row_note,
            )
        )
    return rows


# --------------------------------------------------------------------------------------
# Report
# --------------------------------------------------------------------------------------

#: Columns of table.csv.
#: The files that :meth:`ValidationReport.write` puts into its folder.
REPORT_FILES: tuple[str, ...] = ("table.md", "table.csv")

CSV_COLUMNS: tuple[str, ...] = (
    "speed_kmh",
    "quantity",
    "label",
    "unit",
    "value",
    "low",
    "high",
    "passed",
    "note",
)


def _csv_value(value: Any) -> Any:
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(value)  # shortest text that reads back to the same float
    return value


@dataclass
class ValidationReport:
    """The outcome of :func:`validate_en50318`.

    Attributes:
        rows: one :class:`ValidationRow` per speed and quantity, speeds in the order run.
        section: the analysis section, m.
        lowpass_hz: the filter of the force statistics, Hz.
        scenario: the scenario's label.
        results: the CaseResult of each speed that ran (for plots and inspection).
        errors: the error text of each speed whose run failed.
        wall_time: wall-clock time of all runs, s.
        files: the files written (table.md, table.csv), if any.
        study_run: through the study engine (``pantors validate en50318 --out``,
            :func:`pantors.study.reports.validate_en50318_study`): the engine's
            :class:`~pantors.study.StudyRun` (cases run and skipped); None otherwise.
    """

    rows: list[ValidationRow]
    section: tuple[float, float] | None = None
    lowpass_hz: float | None = EN50318_LOWPASS_HZ
    scenario: str = "en50318"
    results: dict[float, CaseResult] = field(default_factory=dict)
    errors: dict[float, str] = field(default_factory=dict)
    wall_time: float = 0.0
    files: list[Path] = field(default_factory=list)
    study_run: Any = None

    @property
    def table(self) -> list[dict[str, Any]]:
        """The rows as plain dictionaries (the columns of table.csv)."""
        return [row.as_dict() for row in self.rows]

    @property
    def passed(self) -> bool:
        """True when every quantity at every speed is inside its range."""
        return bool(self.rows) and not self.errors and all(row.passed for row in self.rows)

    @property
    def speeds(self) -> list[float]:
        """The speeds of the table, in order."""
        out: list[float] = []
        for row in self.rows:
            if row.speed_kmh not in out:
                out.append(row.speed_kmh)
        return out

    @property
    def failures(self) -> list[ValidationRow]:
        """The rows outside their range."""
        return [row for row in self.rows if not row.passed]

    def to_markdown(self) -> str:
        """The table side by side with the ranges, each value marked pass or FAIL."""
        speeds = self.speeds
        by_key = {(row.speed_kmh, row.quantity): row for row in self.rows}
        where = (
            "the whole run"
            if self.section is None
            else f"{self.section[0]:g}-{self.section[1]:g} m"
        )
        filt = (
            f"low-pass filtered at {self.lowpass_hz:g} Hz (4th-order Butterworth, zero phase)"
            if self.lowpass_hz is not None
            else "not filtered"
        )
        lines = [
            "# pantors: EN 50318:2002 reference case",
            "",
            f"Scenario `{self.scenario}`; analysis section {where}; contact force {filt}; "
            "contact loss from the raw force. A value passes when it lies in the range, both "
            "ends included, before rounding.",
            "",
        ]
        header = "| quantity | unit |"
        rule = "| --- | --- |"
        for speed in speeds:
            header += f" {speed:g} km/h | range | result |"
            rule += " ---: | :---: | :---: |"
        lines += [header, rule]
        for q in QUANTITIES:
            line = f"| {q.label} | {q.unit} |"
            for speed in speeds:
                row = by_key.get((speed, q.key))
                if row is None:
                    line += " - | - | - |"
                    continue
                value = "-" if row.value is None else f"{row.value:.{q.digits}f}"
                rng = Range(row.low, row.high).text()
                line += f" {value} | {rng} | {'pass' if row.passed else 'FAIL'} |"
            lines.append(line)
        n_fail = len(self.failures)
        lines += [
            "",
            "All quantities are inside their ranges."
            if self.passed
            else f"{n_fail} of {len(self.rows)} values are outside their ranges.",
        ]
        for speed, error in self.errors.items():
            lines.append(f"- {speed:g} km/h did not run: {error}")
        lines += [
            f"- {row.speed_kmh:g} km/h, {row.label}: {row.note}"
            for row in self.rows
            if row.note and row.speed_kmh not in self.errors
        ]
        lines += [
            "",
            "Ranges: EN 50318:2002 as reproduced by Wang et al., IEEE Trans. Power Delivery "
            "(2016), Table III. Inputs and their sources: docs/en50318.md.",
        ]
        return "\n".join(lines) + "\n"

    def to_csv(self, path: str | os.PathLike[str], *, overwrite: bool = False) -> Path:
        """Write the rows as CSV (:data:`CSV_COLUMNS`); return the path.

        Raises:
            OutputFileError: ``path`` exists and ``overwrite`` is False.
        """
        path = Path(path)
        _io.plan([path], overwrite=overwrite)
        with (
            _io.written(path, overwrite=overwrite) as tmp,
            tmp.open("w", newline="", encoding="utf-8") as handle,
        ):
            writer = csv.DictWriter(handle, fieldnames=list(CSV_COLUMNS), lineterminator="\n")
            writer.writeheader()
            for row in self.table:
                writer.writerow({k: _csv_value(row[k]) for k in CSV_COLUMNS})
        return path

    def write(self, out: str | os.PathLike[str], *, overwrite: bool = False) -> list[Path]:
        """Write table.md and table.csv into the folder ``out`` (created if needed).

        Raises:
            OutputFileError: ``out`` is a file, or one of the two exists and ``overwrite``
                is False (nothing is written then).
        """
        md, table = _io.plan_in_folder(out, REPORT_FILES, overwrite=overwrite)
        _io.write_text(md, self.to_markdown(), overwrite=overwrite)
        files = [md, self.to_csv(table, overwrite=overwrite)]
        self.files = files
        return files


# --------------------------------------------------------------------------------------
# Running the case
# --------------------------------------------------------------------------------------


def _core_rejects_catenary(exc: ConfigError) -> bool:
    """True when the compiled core's error says it does not know the catenary wire."""
    text = str(exc)
    return exc.name == "wire.kind" or ("catenary" in text and "unknown variant" in text)


def _check_core_accepts(config: Mapping[str, Any]) -> None:
    """Let the compiled core validate the configuration before any run starts."""
    core = _native.core("validate_config_json")
    try:
        core.validate_config_json(to_json(config))
    except ConfigError as exc:
        if config["wire"]["kind"] == "catenary" and _core_rejects_catenary(exc):
            raise ConfigError(
                "the compiled core does not accept wire.kind = 'catenary' (the extension "
                f"is older than the catenary model; rebuild it): {exc}",
                "wire.kind",
                "'catenary'",
                exc.expected or "a wire kind the compiled core knows",
            ) from exc
        raise


def _show_progress(futures: Mapping[float, Any]) -> None:
    """A tqdm bar of the finished runs until every run has finished."""
    from tqdm import tqdm

    speed_of = {future: speed for speed, future in futures.items()}
    pending = set(futures.values())
    tick = sys.stderr.isatty()  # redraw each second only where it overwrites itself
    with tqdm(total=len(pending), desc="EN 50318", unit="run", file=sys.stderr) as bar:
        while pending:
            done, pending = wait(pending, timeout=1.0, return_when=FIRST_COMPLETED)
            if done:
                finished = ", ".join(f"{speed_of[f]:g}" for f in done)
                bar.set_postfix_str(f"{finished} km/h done", refresh=False)
                bar.update(len(done))
            elif tick:
                bar.refresh()


def validate_en50318(
    speeds: Sequence[float] = (250, 300),
    *,
    scenario: str | os.PathLike[str] | Mapping[str, Any] | None = "en50318",
    out: str | os.PathLike[str] | None = None,
    overrides: Mapping[str, Any] | None = None,
    workers: int | None = None,
    overwrite: bool = False,
    progress: bool = False,
) -> ValidationReport:
    """Run the EN 50318:2002 reference case at each speed and compare with the ranges.

    Args:
        speeds: km/h, each one at which the standard gives ranges (250, 300).
        scenario: the preset ``en50318`` by default; a file or mapping of the same form.
        out: a folder to write table.md and table.csv into (None: write nothing).
        overrides: values by dotted name, applied to every run (e.g. to check
            convergence with ``{"solver.dt": 1e-4}``).
        workers: parallel threads; default: one per speed, at most ``os.cpu_count()``.
        overwrite: replace table.md and table.csv in ``out`` if they exist (otherwise
            an existing one is an error, raised before any run starts).
        progress: show a progress bar (tqdm) on stderr: the cases done and the elapsed
            time, which ticks every second on a terminal.

    Returns:
        The report; ``report.passed`` says whether every value is inside its range. A run
        that fails (it did not converge, say) gives failed rows and an entry in
        ``report.errors``; the other speeds are still evaluated.

    Raises:
        ConfigError: (also a ValueError) no speed, or a speed without reference ranges.
        ConfigError: the scenario or an override is invalid, or the compiled core does not
            accept it (``name == "wire.kind"`` when it does not know the catenary yet);
            raised before any run starts.
        OutputFileError: ``out`` cannot be written (a file, or existing tables without
            ``overwrite``); raised before any run starts.
        CoreUnavailableError: the compiled extension is not built.
    """
    speeds = [_reference_speed(s) for s in speeds]
    if not speeds:
        speeds_text = ", ".join(f"{s:g}" for s in EN50318_RANGES)
        raise ConfigError(
            f"speeds = [] is invalid: validate_en50318 needs at least one speed "
            f"({speeds_text} km/h)",
            "speeds",
            "[]",
            f"at least one of {speeds_text} (km/h)",
        )
    configs = [build_config(s, scenario=scenario, overrides=overrides) for s in speeds]
    section = analysis_section(configs[0])
    for config in configs:
        _check_core_accepts(config)
    if out is not None:
        _io.plan_in_folder(out, REPORT_FILES, overwrite=overwrite)

    def job(speed: float) -> CaseResult:
        return run_case(speed, scenario=scenario, overrides=overrides)

    start = time.perf_counter()
    rows: list[ValidationRow] = []
    results: dict[float, CaseResult] = {}
    errors: dict[float, str] = {}
    n_workers = workers or min(len(speeds), os.cpu_count() or 1)
    with ThreadPoolExecutor(max_workers=n_workers) as pool:
        futures = {speed: pool.submit(job, speed) for speed in speeds}
        if progress:
            _show_progress(futures)
        for speed, future in futures.items():
            try:
                result = future.result()
            except (PantorsError, ValueError) as exc:
                errors[speed] = f"{type(exc).__name__}: {exc}"
                rows += compare({}, speed, note=f"the run failed: {errors[speed]}")
                continue
            results[speed] = result
            measured = evaluate(result, section)
            rows += compare(measured, speed)
    report = ValidationReport(
        rows=rows,
        section=section,
        lowpass_hz=EN50318_LOWPASS_HZ,
        scenario=_scenario_label(scenario),
        results=results,
        errors=errors,
        wall_time=time.perf_counter() - start,
    )
    if out is not None:
        report.write(out, overwrite=overwrite)
    return report
