"""The ``pantors`` command line.

::

    pantors paper --out DIR [--workers N | --scheduler ADDRESS] [--speeds 100 150 ...]
                [--set solver.dt=5e-5]
    pantors run --speed 300 --control vc [--scenario S] [--set x_end=50] [--plot f.png]
                [--save r.npz]
    pantors config [--scenario S] [--set ...] [--toml | --schema | --list]
    pantors tf [--set pantograph.masses=[12,5,10.38]]
    pantors identify data.csv --model 3mass [--input force_strip|force_frame|base]
                [--output strip] [--kind receptance|accelerance] [--fix c2=0.11]
                [--plot fit.png] [--toml out.toml]
    pantors validate en50318 [--speeds 250 300] [--out DIR] [--workers N] [--set ...]
    pantors study run SPEC.toml --out results.zarr [--scheduler ADDRESS] [--workers N]
    pantors study status results.zarr
    pantors study plot results.zarr [--out DIR] [--metrics std cf] [--axis speed_kmh]

Errors in the input print one clear line and exit with status 2 (no traceback); a run
that does not converge exits with 1, an internal error of the core with 3. Every output
path (``--save``, ``--plot``, ``--out``, ``--toml``) is checked before the run starts: its
suffix, and that no file is there already unless ``--overwrite`` is given; files are never
written through a symlink, and every file written is listed. A closed output pipe
(``pantors config | head``) ends the command quietly with status 141, like other tools.

Start-up is kept short: this module imports only the standard library, :mod:`pantors.errors`
and :mod:`pantors._io` at import time; numpy, scipy, matplotlib and the compiled core are
imported by the subcommand that needs them (``pantors --help`` imports none of them;
``benchmarks/bench_cli_start.py`` measures it).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import sys
import warnings
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

from . import _io
from .errors import (
    ConfigError,
    ConvergenceError,
    CoreUnavailableError,
    InternalError,
    OutputFileError,
    PantorsWarning,
)

__all__ = ["main"]

EXIT_INPUT = 2
EXIT_FAILED = 1
EXIT_INTERNAL = 3
EXIT_BROKEN_PIPE = 141  # 128 + SIGPIPE, what a shell reports for a tool that met a closed pipe


def _overwrite_arg(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--overwrite", action="store_true", help="replace output files that exist already"
    )


def _figure_suffixes() -> list[str]:
    from matplotlib.backend_bases import FigureCanvasBase

    return [f".{s}" for s in FigureCanvasBase.get_supported_filetypes()]


def _plan_outputs(groups: Sequence[Sequence[Path]], overwrite: bool) -> None:
    """Check every output path of a command before it runs; no two may be the same file."""
    seen: dict[str, Path] = {}
    for paths in groups:
        _io.plan(paths, overwrite=overwrite)
        for path in paths:
            key = os.path.normcase(os.path.abspath(path))
            if key in seen:
                raise OutputFileError(
                    f"two outputs of this command would be the same file {str(path)!r}",
                    str(path),
                    "distinct output paths",
                )
            seen[key] = path


def _overrides(assignments: Sequence[str] | None) -> dict[str, Any]:
    from .config import parse_assignment

    out: dict[str, Any] = {}
    for text in assignments or ():
        name, value = parse_assignment(text)
        out[name] = value
    return out


def _section(
    values: Sequence[float] | None, config: dict[str, Any] | None = None
) -> tuple[float, float] | None:
    """The ``--section X_FROM X_TO`` pair, checked against the line of ``config``.

    A section that reaches beyond the part of the line that the run covers (x_start to
    x_end) but overlaps it prints a warning: the metrics cover the overlap.

    Raises:
        ConfigError: X_FROM >= X_TO, the section reaches outside the line (0 to its
            length), or it does not overlap the run at all.
    """
    if values is None:
        return None
    x_from, x_to = float(values[0]), float(values[1])
    given = f"--section {x_from:g} {x_to:g}"
    if not (math.isfinite(x_from) and math.isfinite(x_to)) or x_to <= x_from:
        raise ConfigError(
            f"{given} is invalid: X_FROM must be below X_TO (positions along the line, m)",
            "--section",
            f"{x_from:g} {x_to:g}",
            "X_FROM < X_TO, in m",
        )
    if config is None:
        return x_from, x_to
    from .config import line_length

    length = line_length(config)
    if x_from < 0.0 or x_to > length:
        raise ConfigError(
            f"{given} m reaches outside the line, which is {length:g} m long (0 to "
            f"{length:g} m); give a section within it",
            "--section",
            f"{x_from:g} {x_to:g}",
            f"0 <= X_FROM < X_TO <= {length:g} (m, the line's length)",
        )
    x_start = float(config.get("x_start") or 0.0)
    x_end = float(config.get("x_end") or length)
    if x_to <= x_start or x_from >= x_end:
        raise ConfigError(
            f"{given} m lies outside the run: the contact point travels from "
            f"x_start = {x_start:g} m to x_end = {x_end:g} m of the {length:g} m line; give a "
            "section within it (or move x_start / x_end with --set)",
            "--section",
            f"{x_from:g} {x_to:g}",
            f"{x_start:g} <= X_FROM < X_TO <= {x_end:g} (m)",
        )
    if x_from < x_start or x_to > x_end:
        print(
            f"pantors: warning: {given} m reaches beyond the run (x_start = {x_start:g} m to "
            f"x_end = {x_end:g} m of the {length:g} m line); the metrics cover "
            f"{max(x_from, x_start):g}-{min(x_to, x_end):g} m only",
            file=sys.stderr,
        )
    return x_from, x_to


def _scenario_args(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--scenario",
        default="paper2013",
        help="preset name (%(default)s; see `pantors config --list`) or a TOML file",
    )
    parser.add_argument(
        "--set",
        dest="overrides",
        action="append",
        metavar="NAME=VALUE",
        help="override a field by dotted name, e.g. --set solver.dt=5e-5 (repeatable)",
    )


def _metric_args(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--section",
        nargs=2,
        type=float,
        metavar=("X_FROM", "X_TO"),
        help="evaluate the metrics between these positions, m (default: the two central "
        "spans of a line of more than 2 spans, else the whole run)",
    )
    parser.add_argument(
        "--sample-interval",
        type=float,
        default=0.02,
        help="CF sampling interval, s (default %(default)s, as in the paper)",
    )
    parser.add_argument(
        "--lowpass",
        type=float,
        default=20.0,
        help="low-pass cut-off of the statistics, Hz (default %(default)s; 0: no filter)",
    )


class _VersionAction(argparse.Action):
    """``--version``: looks the version up only when asked (it costs an import)."""

    def __init__(self, option_strings: Sequence[str], dest: str, **kwargs: Any) -> None:
        kwargs.setdefault("help", "print the version and exit")
        super().__init__(option_strings, dest, nargs=0, default=argparse.SUPPRESS, **kwargs)

    def __call__(self, parser: argparse.ArgumentParser, *_: Any, **__: Any) -> None:
        from . import __version__

        print(f"pantors {__version__}")
        parser.exit()


class _LazyChoices(Sequence[str]):
    """The valid values of an option, read from ``pantors.<module>.<name>`` on first use.

    argparse only looks at the choices when it checks a value or prints the option's
    help, so ``pantors --help`` does not import the module (and numpy with it).
    """

    def __init__(self, module: str, name: str) -> None:
        self._module, self._name = module, name

    def _values(self) -> tuple[str, ...]:
        import importlib

        return tuple(getattr(importlib.import_module(self._module, __package__), self._name))

    def __getitem__(self, index: Any) -> Any:
        return self._values()[index]

    def __len__(self) -> int:
        return len(self._values())

    def __contains__(self, value: object) -> bool:
        return value in self._values()


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``pantors`` command."""
    parser = argparse.ArgumentParser(
        prog="pantors",
        description="Pantograph - overhead contact wire interaction with active control: "
        "simulate a pantograph running along a flexible contact line (the paper's trolley "
        "wire or a simple catenary), evaluate the contact force, identify a pantograph from "
        "a shaker test. `pantors COMMAND --help` describes each command.",
        epilog="Exit status: 0 success, 1 a failed run or check, 2 bad input, 3 internal error.",
    )
    parser.add_argument("--version", action=_VersionAction)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True

    paper = sub.add_parser(
        "paper",
        help="run the study of Abdullah et al. (2013): figures and tables",
        description="Run speeds 100-400 km/h with and without VC control through the "
        "study engine (local processes or a dask.distributed scheduler, with a progress "
        "bar) and write the figures (Figs. 6-10), results.csv and results.md. The cases "
        "are kept in the study store OUT/cases.zarr: after an interruption (Ctrl-C) the "
        "same command skips the finished cases and computes only the rest. The tables and "
        "figures of a finished study are replaced only with --overwrite (which reuses the "
        "store of the same study and replaces that of a study with other settings).",
    )
    paper.add_argument(
        "--out", required=True, type=Path, help="output folder (the store: OUT/cases.zarr)"
    )
    paper.add_argument(
        "--workers",
        type=int,
        default=None,
        help="local processes (default: one per core; 0: in this process)",
    )
    paper.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="run on this dask.distributed scheduler (tcp://host:8786)",
    )
    paper.add_argument(
        "--speeds", type=float, nargs="+", default=None, help="speeds, km/h (default 100..400)"
    )
    paper.add_argument("--controls", nargs="+", default=None, help="controls (default: none vc)")
    paper.add_argument(
        "--retry-failed",
        action="store_true",
        help="run again the cases that failed in an earlier run (kept in OUT/cases.zarr)",
    )
    paper.add_argument("--no-progress", action="store_true", help="no progress bar")
    _overwrite_arg(paper)
    _scenario_args(paper)
    _metric_args(paper)

    run = sub.add_parser(
        "run",
        help="run one case and print its metrics",
        description="Run one case (a speed, a control, a scenario with overrides) and print "
        "the paper's cost function CF (eq. 2), the contact-loss ratio and the contact-force "
        "statistics; optionally plot it and save every channel.",
    )
    run.add_argument("--speed", type=float, required=True, help="train speed, km/h")
    run.add_argument("--control", default="none", help="none (default) or vc")
    _scenario_args(run)
    _metric_args(run)
    run.add_argument("--plot", type=Path, help="write an overview figure (PNG, PDF, SVG)")
    run.add_argument("--save", type=Path, help="save the result (.npz, or .csv + .json)")
    run.add_argument("--json", action="store_true", help="print the metrics as JSON")
    run.add_argument(
        "--report",
        action="store_true",
        help="print the engineer's report: CF three ways (eq. 2, its phase spread, full "
        "resolution), 0-5/5-20 Hz statistics, PSD peaks, uplift, holder forces and the "
        "EN 50367-style checks (with --json: under 'report')",
    )
    _overwrite_arg(run)

    config = sub.add_parser(
        "config",
        help="print the resolved configuration",
        description="Print the configuration that a run would use (the scenario with its "
        "overrides, every default filled in and validated) as JSON or TOML; or every field "
        "of the schema with its default, range and unit; or the preset scenarios. Runs "
        "nothing.",
    )
    config.add_argument(
        "--speed", type=float, default=None, help="train speed, km/h (default: the scenario's)"
    )
    config.add_argument("--control", default=None, help="none or vc (default: the scenario's)")
    _scenario_args(config)
    form = config.add_mutually_exclusive_group()
    form.add_argument("--toml", action="store_true", help="as TOML (a scenario file)")
    form.add_argument("--schema", action="store_true", help="every field, as Markdown")
    form.add_argument("--list", action="store_true", help="the preset scenarios")

    tf = sub.add_parser(
        "tf",
        help="print the pantograph's transfer functions G1, G2, K",
        description="Print the transfer functions G1 (roof displacement to strip), G2 "
        "(control force to strip) and K = G1/G2 (the VC controller) of the scenario's "
        "pantograph, as numerator and denominator coefficients in descending powers of s.",
    )
    _scenario_args(tf)

    validate = sub.add_parser(
        "validate",
        help="run a reference case and compare it with the published ranges (en50318)",
        description="Run the EN 50318:2002 reference case at 250 and 300 km/h, print its "
        "contact-force statistics side by side with the standard's ranges, marked pass or "
        "FAIL, and exit with status 1 when any value is outside its range.",
    )
    validate.add_argument("case", choices=("en50318",), help="the reference case")
    validate.add_argument(
        "--speeds", type=float, nargs="+", default=None, help="km/h (default: 250 300)"
    )
    validate.add_argument(
        "--out",
        type=Path,
        default=None,
        help="write table.md and table.csv, and keep the cases in OUT/cases.zarr (the study "
        "engine: run again after Ctrl-C, it does only the rest)",
    )
    validate.add_argument(
        "--workers",
        type=int,
        default=None,
        help="with --out or --store: local processes (default: one per core; 0: in this "
        "process); without: threads (default: one per speed)",
    )
    validate.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="with --out or --store: run on this dask.distributed scheduler (tcp://host:8786)",
    )
    _overwrite_arg(validate)
    validate.add_argument("--no-progress", action="store_true", help="no progress bar")
    validate.add_argument(
        "--store",
        type=Path,
        default=None,
        help="keep the cases in this zarr store instead of OUT/cases.zarr (see `pantors study`)",
    )
    validate.add_argument(
        "--scenario",
        default="en50318",
        help="preset name (%(default)s) or a TOML file of the same form",
    )
    validate.add_argument(
        "--set",
        dest="overrides",
        action="append",
        metavar="NAME=VALUE",
        help="override a field by dotted name, e.g. --set solver.dt=1e-4 (repeatable)",
    )
    _identify_args(sub)
    _study_args(sub)
    return parser


def _lowpass(value: float) -> float | None:
    return None if value <= 0 else value


def _cmd_paper(args: argparse.Namespace) -> int:
    from .paper import DEFAULT_CONTROLS, DEFAULT_SPEEDS, STORE_NAME, run_study
    from .simulation import build_config

    overrides = _overrides(args.overrides)
    section = _section(args.section, build_config(scenario=args.scenario, overrides=overrides))
    try:
        with _dask_client(args.scheduler) as client:
            study = run_study(
                args.out,
                speeds=args.speeds or DEFAULT_SPEEDS,
                controls=args.controls or DEFAULT_CONTROLS,
                workers=args.workers,
                client=client,
                scenario=args.scenario,
                overrides=overrides,
                section=section,
                sample_interval=args.sample_interval,
                lowpass_hz=_lowpass(args.lowpass),
                progress=not args.no_progress,
                overwrite=args.overwrite,
                retry_failed=args.retry_failed,
            )
    except KeyboardInterrupt:
        return _interrupted(args.out / STORE_NAME)
    print((study.out / "results.md").read_text(encoding="utf-8"))
    run = study.study_run
    if run is not None:
        print(
            f"{run.computed} case(s) run, {run.skipped} finished before, on {run.executor}; "
            f"the cases are in {study.store}"
        )
    print(f"wrote {len(study.files)} files to {study.out} in {study.wall_time:.1f} s:")
    for path in study.files:
        print(f"  {path}")
    if study.failed:
        for row in study.failed:
            print(
                f"pantors: case {row['speed_kmh']:g} km/h {row['control']} failed: {row['error']}",
                file=sys.stderr,
            )
        return EXIT_FAILED
    return 0


def _format_run(result: Any, metrics: dict[str, Any]) -> str:
    from . import __version__

    stats = result.stats
    section = metrics["section"]
    where = "whole run" if section is None else f"{section[0]:g}-{section[1]:g} m"
    filt = f"{metrics['lowpass_hz']:g} Hz low-pass" if metrics["lowpass_hz"] is not None else "raw"
    uplift = metrics["max_support_uplift"]
    lines = [
        f"pantors {__version__}: {result.speed_kmh:g} km/h, control {result.control!r}, "
        f"scenario {result.metadata.get('scenario', '?')}",
        f"  simulated {result.simulated_time:.3f} s in {result.wall_time:.2f} s wall "
        f"(wall/simulated = {result.realtime_factor:.2f}); {stats.get('steps', '?')} steps, "
        f"{stats.get('newton_iterations', '?')} Newton iterations, "
        f"{stats.get('factorizations', '?')} factorizations",
        f"  CF (eq. 2, {metrics['sample_interval']:g} s sampling, {where}): "
        f"{metrics['cf']:.4g} N m",
        f"  contact loss: {metrics['contact_loss_percent']:.3f} % of the time",
        f"  contact force ({filt}): mean {metrics['mean']:.2f} N, std {metrics['std']:.2f} N, "
        f"max {metrics['max']:.2f} N, min {metrics['min']:.2f} N",
        f"  mean + 3 sigma {metrics['mean_plus_3sigma']:.2f} N, "
        f"mean - 3 sigma {metrics['mean_minus_3sigma']:.2f} N",
    ]
    if uplift is not None:
        lines.append(f"  max uplift at supports: {1e3 * uplift:.2f} mm")
    lines += [f"  warning: {w}" for w in result.warnings]
    return "\n".join(lines)


def _cmd_run(args: argparse.Namespace) -> int:
    from .metrics import summary
    from .result import CaseResult
    from .simulation import build_config, run_case

    # Check every output before the run: suffixes, existing files, no two the same.
    outputs: list[list[Path]] = []
    if args.plot is not None:
        outputs.append([_io.check_suffix(args.plot, _figure_suffixes(), "a figure")])
    if args.save is not None:
        outputs.append(CaseResult.save_paths(args.save))
    _plan_outputs(outputs, args.overwrite)
    overrides = _overrides(args.overrides)
    # Check the section against the line before the run, not after it.
    section = _section(
        args.section,
        build_config(args.speed, args.control, scenario=args.scenario, overrides=overrides),
    )
    result = run_case(args.speed, args.control, scenario=args.scenario, overrides=overrides)
    metrics = summary(
        result,
        section=section,
        sample_interval=args.sample_interval,
        lowpass_hz=_lowpass(args.lowpass),
    )
    engineer_report = None
    if args.report:
        from .reporting import report

        engineer_report = report(
            result,
            section=section,
            sample_interval=args.sample_interval,
            lowpass_hz=_lowpass(args.lowpass),
        )
    if args.json:
        payload = {
            "speed_kmh": result.speed_kmh,
            "control": result.control,
            "metrics": metrics,
            "stats": result.stats,
            "wall_time": result.wall_time,
            "warnings": result.warnings,
            "version": result.version,
        }
        if engineer_report is not None:
            payload["report"] = engineer_report.as_dict()
        print(json.dumps(payload, indent=1, default=_json_default))
    else:
        print(_format_run(result, metrics))
        if engineer_report is not None:
            print()
            print(engineer_report.to_markdown(), end="")
    if args.plot is not None:
        from .plotting import plot_case

        with _io.written(args.plot, overwrite=args.overwrite) as tmp:
            plot_case(result, lowpass_hz=_lowpass(args.lowpass), path=tmp)
        print(f"  figure: {args.plot}")
    if args.save is not None:
        for path in result.write(args.save, overwrite=args.overwrite):
            print(f"  saved: {path}")
    return 0


def _json_default(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return str(value)


def _cmd_config(args: argparse.Namespace) -> int:
    from .config import describe_schema, list_scenarios, to_toml
    from .simulation import build_config

    if args.list:
        print("\n".join(list_scenarios()))
        return 0
    if args.schema:
        print(describe_schema(), end="")
        return 0
    config = build_config(
        args.speed, args.control, scenario=args.scenario, overrides=_overrides(args.overrides)
    )
    print(to_toml(config) if args.toml else json.dumps(config, indent=1), end="")
    if not args.toml:
        print()
    return 0


#: What each transfer function of ``pantors tf`` is (see pantors.transfer_functions).
_TF_MEANING = {
    "g1": "Y_p1(s) / Y_B(s): strip displacement per roof (car-body) displacement, eq. 7",
    "g2": "Y_p1(s) / F_c(s): strip displacement per control force on the frame, eq. 9",
    "k": "G1 / G2 after cancelling common factors: the VC controller",
    "k_unreduced": "num(G1) den(G2) / (den(G1) num(G2)), the product form (cf. eq. 13)",
}


def _polynomial_line(part: str, coeffs: Sequence[float]) -> str:
    order = len(coeffs) - 1
    powers = f"s^{order} .. s^0" if order > 0 else "s^0"
    return f"  {part} ({powers}): " + " ".join(f"{x:.6g}" for x in coeffs)


def _cmd_tf(args: argparse.Namespace) -> int:
    from .simulation import build_config, transfer_functions

    config = build_config(scenario=args.scenario, overrides=_overrides(args.overrides))
    tfs = transfer_functions(config["pantograph"])
    print(
        "Transfer functions of the pantograph, H(s) = num(s) / den(s); the coefficients "
        "are in descending powers of s (the first multiplies the highest power, the last "
        "is the constant term), as in numpy.polyval and scipy.signal."
    )
    for name, tf in tfs.items():
        meaning = _TF_MEANING.get(name)
        print(f"{name}: {meaning}" if meaning else f"{name}:")
        print(_polynomial_line("num", tf["num"]))
        print(_polynomial_line("den", tf["den"]))
    return 0


def _identify_args(sub: Any) -> None:
    ident = sub.add_parser(
        "identify",
        help="fit the pantograph chain to a shaker-test record (FRF or time series)",
        description="Fit the masses, springs and dampers of the n-mass chain to a CSV file "
        "with the columns frequency_hz, re, im [, coherence] (a complex FRF) or time, "
        "excitation, response (time series: H1 estimate, coherence-weighted). Prints the "
        "parameters with their uncertainties, the poorly determined ones, the natural "
        "frequencies and damping ratios.",
    )
    ident.add_argument("data", type=Path, help="CSV file")
    ident.add_argument(
        "--model", default="3mass", help="chain: 2mass or 3mass (1mass-6mass; default %(default)s)"
    )
    ident.add_argument(
        "--input",
        default="force_strip",
        choices=_LazyChoices(".identify", "INPUTS"),
        metavar="INPUT",
        help="excitation: %(choices)s (default %(default)s)",
    )
    ident.add_argument(
        "--output", default="strip", help="response: strip, head, frame or a mass index"
    )
    ident.add_argument(
        "--kind",
        default="receptance",
        choices=_LazyChoices(".identify", "KINDS"),
        metavar="KIND",
        help="FRF quantity: %(choices)s (default %(default)s): displacement or "
        "acceleration per force",
    )
    ident.add_argument(
        "--fix",
        action="append",
        metavar="NAME=VALUE",
        help="hold a parameter at a known value, e.g. --fix c2=0.11 (repeatable; names "
        "m1.., k1.., c1..)",
    )
    ident.add_argument(
        "--initial", type=Path, help="TOML file whose [pantograph] section is the start"
    )
    ident.add_argument(
        "--f-range", nargs=2, type=float, metavar=("LOW", "HIGH"), help="fit band, Hz"
    )
    ident.add_argument(
        "--method",
        default="frf",
        choices=("frf", "time"),
        help="time series: fit the FRF (default) or refine on the time series",
    )
    ident.add_argument(
        "--allow-poor-fit", action="store_true", help="report a poor fit instead of failing"
    )
    ident.add_argument("--plot", type=Path, help="measured vs fitted FRF (PNG, PDF, SVG)")
    ident.add_argument("--toml", type=Path, help="write the fitted [pantograph] section")
    _overwrite_arg(ident)


def _cmd_identify(args: argparse.Namespace) -> int:
    from .config import parse_assignment, read_toml
    from .identify import FitError, FrequencyResponse, fit_pantograph, parse_model, read_csv

    fixed: dict[str, Any] = {}
    for text in args.fix or ():
        name, value = parse_assignment(text)
        fixed[name] = value
    initial = None
    if args.initial is not None:
        initial = read_toml(args.initial).get("pantograph")
        if not isinstance(initial, dict):
            raise ConfigError(
                f"{str(args.initial)!r} has no [pantograph] section", "--initial", "", ""
            )
    outputs: list[list[Path]] = []
    if args.plot is not None:
        outputs.append([_io.check_suffix(args.plot, _figure_suffixes(), "a figure")])
    if args.toml is not None:
        outputs.append([_io.check_suffix(args.toml, [".toml"], "the [pantograph] section")])
    _plan_outputs(outputs, args.overwrite)
    output: Any = int(args.output) if args.output.isdigit() else args.output
    options: dict[str, Any] = {
        "n_masses": parse_model(args.model),
        "input": args.input,
        "output": output,
        "kind": args.kind,
        "fixed": fixed or None,
        "initial": initial,
        "f_range": None if args.f_range is None else tuple(args.f_range),
        "allow_poor_fit": args.allow_poor_fit,
    }
    data = read_csv(args.data)
    try:
        if isinstance(data, FrequencyResponse):
            result = fit_pantograph(
                data.frequencies,
                data.values,
                coherence=data.coherence,
                averages=data.averages,
                **options,
            )
        else:
            time, excitation, response = data
            result = fit_pantograph(
                time=time,
                excitation=excitation,
                response=response,
                method=args.method,
                **options,
            )
    except FitError as exc:
        print(f"pantors: the fit failed: {exc}", file=sys.stderr)
        if exc.result is not None:
            print(exc.result.summary(), file=sys.stderr)
        return EXIT_FAILED
    print(result.summary())
    if args.plot is not None:
        with _io.written(args.plot, overwrite=args.overwrite) as tmp:
            result.plot(tmp)
        print(f"  figure: {args.plot}")
    if args.toml is not None:
        with _io.written(args.toml, overwrite=args.overwrite) as tmp:
            result.to_toml(tmp)
        print(f"  [pantograph] section: {args.toml}")
    return 0


_COMMANDS = {
    "paper": _cmd_paper,
    "run": _cmd_run,
    "config": _cmd_config,
    "tf": _cmd_tf,
    "identify": _cmd_identify,
}


def _cmd_validate(args: argparse.Namespace) -> int:
    from .validation import EN50318_SPEEDS, REPORT_FILES, validate_en50318

    overrides = _overrides(args.overrides)
    store = args.store
    if store is None and args.out is not None:
        from .paper import STORE_NAME

        store = args.out / STORE_NAME
    if store is not None:
        # Through the study engine: the cases go to the store as they finish, and the same
        # command after an interrupt runs only the rest. The tables are checked before any
        # case runs (an existing table.md needs --overwrite, as everywhere).
        from .study.reports import validate_en50318_study

        if args.out is not None:
            _io.plan_in_folder(args.out, REPORT_FILES, overwrite=args.overwrite)
        try:
            with _dask_client(args.scheduler) as client:
                report = validate_en50318_study(
                    store,
                    args.speeds or EN50318_SPEEDS,
                    scenario=args.scenario,
                    overrides=overrides,
                    workers=args.workers,
                    client=client,
                    progress=not args.no_progress,
                )
        except KeyboardInterrupt:
            return _interrupted(store)
        if args.out is not None:
            report.files = report.write(args.out, overwrite=args.overwrite)
        run = report.study_run
        done = f"{run.computed} case(s) run, {run.skipped} finished before ({store})"
    else:
        if args.scheduler:
            raise ConfigError(
                "--scheduler needs --out or --store: the cases of a cluster go to a study "
                "store",
                "--scheduler",
                repr(args.scheduler),
                "with --out DIR or --store PATH",
            )
        report = validate_en50318(
            args.speeds or EN50318_SPEEDS,
            scenario=args.scenario,
            out=None,
            overrides=overrides,
            workers=args.workers,
            overwrite=args.overwrite,
            progress=not args.no_progress,
        )
        done = f"ran {len(report.results)} case(s)"
    print(report.to_markdown(), end="")
    print(f"{done} in {report.wall_time:.1f} s")
    for path in report.files:
        print(f"  wrote {path}")
    return 0 if report.passed else EXIT_FAILED


_COMMANDS["validate"] = _cmd_validate


# -- pantors study -----------------------------------------------------------------------


def _study_args(sub: Any) -> None:
    study = sub.add_parser(
        "study",
        help="run, inspect and plot sweeps and Monte Carlo studies (docs/studies.md)",
        description="Run a study specification (TOML: a base scenario, grid and random "
        "dimensions) into a zarr store that fills case by case and resumes where it "
        "stopped; show its status; draw its figures.",
    )
    actions = study.add_subparsers(
        dest="study_command", metavar="ACTION", help="run, status or plot"
    )
    actions.required = True
    run = actions.add_parser(
        "run",
        help="run (or resume) a study",
        description="Run every case of a study specification that is not in the store yet "
        "(on local processes or a dask.distributed scheduler) and add it to the store.",
    )
    run.add_argument(
        "spec", help="the study specification (TOML), or a built-in one: paper, en50318"
    )
    run.add_argument("--out", required=True, type=Path, help="the zarr store (results.zarr)")
    run.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="run on this dask.distributed scheduler (tcp://host:8786)",
    )
    run.add_argument(
        "--workers",
        type=int,
        default=None,
        help="local processes (default: one per core; 0: in this process)",
    )
    run.add_argument(
        "--retries",
        type=int,
        default=2,
        help="resubmissions of a case whose worker died (default %(default)s)",
    )
    run.add_argument(
        "--retry-failed",
        action="store_true",
        help="run again the cases that failed in an earlier run",
    )
    run.add_argument("--no-progress", action="store_true", help="no progress bar")
    status = actions.add_parser(
        "status",
        help="how far a study store is",
        description="Print how many cases of a study store are done, failed or still to run.",
    )
    status.add_argument("store", type=Path, help="the zarr store")
    status.add_argument(
        "--en50318",
        action="store_true",
        help="also print the EN 50318 table (a study over speed_kmh, as `study run en50318`)",
    )
    status.add_argument(
        "--summary",
        action="store_true",
        help="also print the spread of each metric over the random axes (n, mean, std, "
        "P5, P50, P95, min, max) per combination of the grid axes",
    )
    status.add_argument(
        "--metrics",
        nargs="+",
        default=None,
        help="metrics of --summary (default: std max min contact_loss uplift)",
    )
    status.add_argument(
        "--against",
        metavar="AXIS=VALUE",
        default=None,
        help="also print each value of the grid axis AXIS against its value VALUE (the "
        "one-at-a-time sensitivity table, e.g. --against input=preset)",
    )
    plot = actions.add_parser(
        "plot",
        help="draw the standard figures of a study",
        description="Draw a metric against a grid axis with the Monte Carlo spread as a band, "
        "and histograms of the random dimensions' outcomes.",
    )
    plot.add_argument("store", type=Path, help="the zarr store")
    plot.add_argument(
        "--out",
        type=Path,
        default=None,
        help="folder of the figures (default: STORE/study/figures)",
    )
    plot.add_argument(
        "--metrics",
        nargs="+",
        default=None,
        help="metrics to draw (default: std contact_loss cf max min)",
    )
    plot.add_argument("--axis", default=None, help="grid axis on the x axis (default: first)")


@contextlib.contextmanager
def _dask_client(address: str | None) -> Iterator[Any]:
    """A ``dask.distributed.Client`` of the scheduler at ``address`` (None: no client),
    closed at the end."""
    if not address:
        yield None
        return
    from distributed import Client

    client = Client(address)
    try:
        yield client
    finally:
        client.close()


def _interrupted(store: Path) -> int:
    """Say how far an interrupted study got; the exit status of Ctrl-C."""
    from . import study

    counts = study.summary_counts(store) if study.is_store(store) else None
    done = f"{counts['done'] + counts['failed']} of {counts['cells']}" if counts else "no"
    print(
        f"pantors: interrupted: {done} cases are stored in {store}; run the same command "
        "again to do the rest",
        file=sys.stderr,
    )
    return 130


def _cmd_study(args: argparse.Namespace) -> int:
    from . import study

    if args.study_command == "run":
        try:
            with _dask_client(args.scheduler) as client:
                report = study.run(
                    args.spec,
                    args.out,
                    client=client,
                    workers=args.workers,
                    retries=args.retries,
                    progress=not args.no_progress,
                    retry_failed=args.retry_failed,
                )
        except KeyboardInterrupt:
            return _interrupted(args.out)
        print(
            f"{report.computed} case(s) run, {report.skipped} finished before, "
            f"{report.failed} failed, in {report.wall_time:.1f} s on {report.executor}"
        )
        for line in report.failures:
            print(f"  FAILED {line}")
        print(f"  results: {args.out} (pantors.study.open)")
        return EXIT_FAILED if report.failed else 0
    if args.study_command == "status":
        counts = study.summary_counts(args.store)
        axes = " x ".join(f"{a['name']} ({a['size']})" for a in counts["axes"]) or "(one case)"
        print(f"{counts['path']}: {counts['name'] or 'study'} (pantors {counts['version']})")
        print(f"  axes: {axes}")
        print(
            f"  {counts['done']} done, {counts['failed']} failed, {counts['pending']} not "
            f"run, of {counts['cells']} cases; {counts['wall_time']:.1f} s of case time"
        )
        if args.summary:
            from .study.reports import SPREAD_METRICS, spread_table

            print(spread_table(args.store, args.metrics or SPREAD_METRICS), end="")
        if args.against:
            from .study.reports import SPREAD_METRICS, change_table

            axis, sep, label = args.against.partition("=")
            if not sep or not axis:
                raise ConfigError(
                    f"--against {args.against!r} is invalid: expected AXIS=VALUE, a grid "
                    "axis of the study and one of its values",
                    "--against",
                    repr(args.against),
                    "AXIS=VALUE, a grid axis and one of its values",
                )
            try:
                base: Any = float(label)
            except ValueError:
                base = label
            print(change_table(args.store, axis, base, args.metrics or SPREAD_METRICS), end="")
        if args.en50318:
            from .study.reports import en50318_report

            report = en50318_report(args.store)
            print(report.to_markdown(), end="")
            return 0 if report.passed else EXIT_FAILED
        return 0
    from .study.plots import DEFAULT_METRICS, plot_study

    out = args.out or args.store / "study" / "figures"
    files = plot_study(args.store, out, args.metrics or DEFAULT_METRICS, args.axis)
    for path in files:
        print(f"  wrote {path}")
    if not files:
        print("the study has no grid or random axis: nothing to plot")
    return 0


_COMMANDS["study"] = _cmd_study


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``pantors`` command; return the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        with warnings.catch_warnings():
            # The run warnings are printed with the results; do not repeat them.
            warnings.simplefilter("ignore", PantorsWarning)
            status = _COMMANDS[args.command](args)
            sys.stdout.flush()  # a closed pipe shows here, not at interpreter exit
            return status
    except BrokenPipeError:
        # The reader of our output went away (`pantors config | head`): stop quietly.
        # Point stdout at /dev/null so that the final flush at exit does not fail again.
        with contextlib.suppress(OSError, ValueError):
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
        return EXIT_BROKEN_PIPE
    except ConfigError as exc:
        print(f"pantors: error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    except ConvergenceError as exc:
        print(
            f"pantors: the simulation did not converge: {exc}\n"
            f"  (t = {exc.time:g} s, step {exc.step}, residual {exc.residual:.3g}); try a "
            "smaller solver.dt or a larger solver.max_iterations",
            file=sys.stderr,
        )
        return EXIT_FAILED
    except InternalError as exc:
        print(
            f"pantors: internal error in the core (a bug; please report it with the "
            f"configuration): {exc}",
            file=sys.stderr,
        )
        return EXIT_INTERNAL
    except CoreUnavailableError as exc:
        print(f"pantors: error: {exc}", file=sys.stderr)
        return EXIT_FAILED
    except (OSError, ValueError) as exc:
        print(f"pantors: error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    except KeyboardInterrupt:
        print("pantors: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
