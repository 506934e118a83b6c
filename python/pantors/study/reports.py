"""Tables made from a study store: the Monte Carlo spread of each metric
(:func:`spread_table`, ``pantors study status --summary``) and the EN 50318 comparison of
:mod:`pantors.validation`.

:func:`en50318_report` turns the store of the built-in specification ``en50318``
(``pantors study run en50318 --out en50318.zarr``) into the
:class:`~pantors.validation.ValidationReport` that ``pantors validate en50318`` prints:
each speed's statistics against the standard's ranges, by
:func:`pantors.validation.compare`. The store holds the same quantities in SI units; the
report takes the uplift in mm and the contact loss in percent, as the validation does.
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Mapping, Sequence
from typing import Any

from ..errors import ConfigError
from .store import open_study

__all__ = [
    "change_table",
    "en50318_measured",
    "en50318_report",
    "en50318_spec",
    "spread_table",
    "validate_en50318_study",
]


def en50318_measured(cell: Any) -> dict[str, float | None]:
    """The quantities of :data:`pantors.validation.QUANTITIES` from one cell of a study."""

    def value(name: str, scale: float = 1.0) -> float | None:
        x = float(cell[name])
        return None if not math.isfinite(x) else scale * x

    return {
        "mean": value("mean"),
        "std": value("std"),
        "stat_max": value("mean_plus_3sigma"),
        "stat_min": value("mean_minus_3sigma"),
        "max": value("max"),
        "min": value("min"),
        "uplift": value("uplift", 1e3),
        "contact_loss": value("contact_loss", 100.0),
    }


def en50318_report(data: str | os.PathLike[str] | Any) -> Any:
    """The EN 50318 comparison of a study whose only axis is ``speed_kmh``.

    Args:
        data: the path of the store, or its Dataset (:func:`pantors.study.open`).

    Returns:
        A :class:`pantors.validation.ValidationReport` (``.to_markdown()``,
        ``.passed``); a speed not run yet or failed fails its rows with a note.

    Raises:
        ValueError: the study has other axes than ``speed_kmh``, or a speed at which the
            standard gives no ranges.
    """
    from ..validation import ValidationReport, compare

    ds = open_study(data) if isinstance(data, (str, os.PathLike)) else data
    if list(ds["status"].dims) != ["speed_kmh"]:
        raise ValueError(
            "an EN 50318 table needs a study whose only axis is speed_kmh (as the built-in "
            f"specification en50318); this one has {', '.join(ds['status'].dims) or 'none'}"
        )
    spec = json.loads(ds.attrs["spec"])
    rows = []
    errors: dict[float, str] = {}
    for speed in ds["speed_kmh"].values.tolist():
        cell = ds.sel(speed_kmh=speed)
        status = int(cell["status"])
        note = ""
        if status == 2:
            note = str(cell["error"].item())
            errors[float(speed)] = note
        elif status == 0:
            note = "not run yet"
        measured = en50318_measured(cell) if status == 1 else {}
        rows += compare(measured, float(speed), note)
    section = spec["metrics"].get("section")
    return ValidationReport(
        rows,
        section=None if section is None else (float(section[0]), float(section[1])),
        lowpass_hz=spec["metrics"].get("lowpass_hz"),
        scenario=str(spec["base"].get("scenario", "")),
        errors=errors,
    )


def en50318_spec(
    speeds: Sequence[float] | None = None,
    scenario: str | os.PathLike[str] = "en50318",
    overrides: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """The study specification of ``pantors validate en50318``: the speeds over the
    scenario, evaluated on its analysis section with the standard's 20 Hz filter."""
    from ..simulation import build_config
    from ..validation import EN50318_LOWPASS_HZ, EN50318_SPEEDS, analysis_section

    speeds = [float(s) for s in (speeds or EN50318_SPEEDS)]
    config = build_config(speeds[0], scenario=scenario, overrides=overrides)
    x_from, x_to = analysis_section(config)
    return {
        "name": "EN 50318:2002 reference case",
        "base": {"scenario": os.fspath(scenario), "overrides": dict(overrides or {})},
        "metrics": {"section": [x_from, x_to], "lowpass_hz": EN50318_LOWPASS_HZ},
        "grid": [{"key": "speed_kmh", "values": speeds}],
    }


def validate_en50318_study(
    store: str | os.PathLike[str],
    speeds: Sequence[float] | None = None,
    *,
    scenario: str | os.PathLike[str] = "en50318",
    overrides: Mapping[str, Any] | None = None,
    workers: int | None = None,
    client: Any = None,
    progress: bool = True,
) -> Any:
    """``pantors validate en50318`` through the study engine: run (or resume) the cases
    into the zarr store ``store`` and return the same
    :class:`~pantors.validation.ValidationReport` (without the CaseResults; its
    ``study_run`` is the engine's :class:`~pantors.study.StudyRun`: the cases run and
    skipped)."""
    from .engine import run

    start = time.perf_counter()
    spec = en50318_spec(speeds, scenario, overrides)
    study_run = run(
        spec, store, workers=workers, client=client, progress=progress, label="EN 50318"
    )
    report = en50318_report(store)
    report.wall_time = time.perf_counter() - start
    report.study_run = study_run
    return report


#: Metrics the tables show in other units than the store's: name -> (factor, unit).
_SHOWN_AS: dict[str, tuple[float, str]] = {"contact_loss": (100.0, "%"), "uplift": (1e3, "mm")}


def _shown_as(metric: str) -> tuple[float, str]:
    """The factor from the store's SI value to the table's, and the column heading."""
    from .spec import METRICS

    factor, unit = _SHOWN_AS.get(metric, (1.0, METRICS[metric][0]))
    return factor, f"{metric} ({unit})" if unit and unit != "1" else metric


def _check_metrics(metrics: Sequence[str]) -> None:
    from .spec import METRICS

    for m in metrics:
        if m not in METRICS:
            raise ConfigError(
                f"unknown metric {m!r}", "metrics", repr(m), f"one of {', '.join(METRICS)}"
            )


#: Metrics of :func:`spread_table` by default.
SPREAD_METRICS: tuple[str, ...] = ("std", "max", "min", "contact_loss", "uplift")
#: Quantiles of :func:`spread_table` (the 5th, 50th and 95th percentiles).
SPREAD_QUANTILES: tuple[float, ...] = (0.05, 0.5, 0.95)


def spread_table(
    data: str | os.PathLike[str] | Any, metrics: Sequence[str] = SPREAD_METRICS
) -> str:
    """The spread of each metric over the random axes, per combination of the grid axes.

    One Markdown row per grid cell and metric: the number of finished cases, the mean,
    the standard deviation (``ddof = 1``), the 5th, 50th and 95th percentiles (numpy's
    linear interpolation) and the extremes, over every random axis (all samples of the
    cell). A study without random axes gives one row per case (n = 1). Failed and
    pending cases are left out. The contact loss is given in percent and the uplift in
    mm; the other metrics in their units of :data:`pantors.study.spec.METRICS`.

    Args:
        data: the path of the store, or its Dataset (:func:`pantors.study.open`).
        metrics: names of :data:`~pantors.study.spec.METRICS`.

    Raises:
        ConfigError: (a ValueError) an unknown metric name.
    """
    import itertools

    import numpy as np


    _check_metrics(metrics)
    ds = open_study(data) if isinstance(data, (str, os.PathLike)) else data
    spec = json.loads(ds.attrs["spec"])
    grid = [d["axis"] for d in spec["grid"]]
    head = ["metric", *grid, "n", "mean", "std", "P5", "P50", "P95", "min", "max"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    cells = list(itertools.product(*(ds[a].values.tolist() for a in grid))) or [()]
    for metric in metrics:
        factor, name = _shown_as(metric)
        for cell in cells:
            where = dict(zip(grid, cell, strict=True))
            sub = ds[metric].where(ds["status"] == 1)
            sub = sub.sel(where) if where else sub
            x = factor * np.asarray(sub.values, dtype=float).ravel()
            x = x[np.isfinite(x)]
            coords = [f"{v:g}" if isinstance(v, float) else str(v) for v in cell]
            if x.size == 0:
                row = [name, *coords, "0", *["-"] * 7]
            else:
                q = np.quantile(x, SPREAD_QUANTILES)
                spread = float(np.std(x, ddof=1)) if x.size > 1 else 0.0
                row = [
                    name,
                    *coords,
                    str(x.size),
                    *(f"{v:.4g}" for v in (x.mean(), spread, *q, x.min(), x.max())),
                ]
            lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines) + "\n"


def change_table(
    data: str | os.PathLike[str] | Any,
    axis: str,
    baseline: Any,
    metrics: Sequence[str] = SPREAD_METRICS,
) -> str:
    """Each value of a grid axis against one of them: the one-at-a-time sensitivity table.

    One Markdown table per combination of the other grid axes: a row per value of
    ``axis``, with each metric and, except in the baseline's row, its change from the
    baseline's value in percent (``100·(x/x_baseline − 1)``; an absolute difference in
    percentage points for the contact loss, whose baseline may be zero). Studies with
    random axes give the mean over the samples. The contact loss is given in percent and
    the uplift in mm.

    Args:
        data: the path of the store, or its Dataset (:func:`pantors.study.open`).
        axis: a grid axis of the study (e.g. the ``axis`` of a ``cases`` dimension).
        baseline: the coordinate value (a label of a cases axis) to compare against.
        metrics: names of :data:`~pantors.study.spec.METRICS`.

    Raises:
        ConfigError: (a ValueError) an unknown metric, an axis that is not a grid axis
            of the study, or a baseline that is not one of its values.
    """
    import itertools

    import numpy as np


    _check_metrics(metrics)
    ds = open_study(data) if isinstance(data, (str, os.PathLike)) else data
    spec = json.loads(ds.attrs["spec"])
    grid = [d["axis"] for d in spec["grid"]]
    random = list(dict.fromkeys(d["axis"] for d in spec["random"]))
    if axis not in grid:
        raise ConfigError(
            f"{axis!r} is not a grid axis of the study", "axis", repr(axis), f"one of {grid}"
        )
    labels = ds[axis].values.tolist()
    if baseline not in labels:
        raise ConfigError(
            f"{baseline!r} is not a value of the axis {axis!r}",
            "baseline",
            repr(baseline),
            f"one of {labels}",
        )
    others = [a for a in grid if a != axis]
    blocks = []
    for combo in itertools.product(*(ds[a].values.tolist() for a in others)) or [()]:
        where = dict(zip(others, combo, strict=True))
        head = [axis]
        for m in metrics:
            head.append(_shown_as(m)[1])
            head.append("change (pp)" if m == "contact_loss" else "change (%)")

        def value(metric: str, label: Any, where: dict[str, Any] = where) -> float:
            x = ds[metric].where(ds["status"] == 1).sel({**where, axis: label})
            if random:
                x = x.mean(dim=random, skipna=True)
            return _shown_as(metric)[0] * float(x)

        lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for label in labels:
            row = [f"{label:g}" if isinstance(label, float) else str(label)]
            for m in metrics:
                x, x0 = value(m, label), value(m, baseline)
                row.append(f"{x:.4g}" if np.isfinite(x) else "-")
                if label == baseline or not (np.isfinite(x) and np.isfinite(x0)):
                    row.append("")
                elif m == "contact_loss":
                    row.append(f"{x - x0:+.2f}")
                else:
                    row.append(f"{100.0 * (x / x0 - 1.0):+.1f}" if x0 else "")
            lines.append("| " + " | ".join(row) + " |")
        title = ", ".join(
            f"{k} = {v:g}" if isinstance(v, float) else f"{k} = {v}" for k, v in where.items()
        )
        blocks.append((f"{title}\n\n" if title else "") + "\n".join(lines) + "\n")
    return "\n".join(blocks)
