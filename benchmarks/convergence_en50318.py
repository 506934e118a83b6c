"""Convergence of the EN 50318 case in the time step and the element length.

    python benchmarks/convergence_en50318.py [--speed 300] [--workers 2] [--linearized]
        [--json out.json] [--settings DT:H [DT:H ...]]

Runs the ``en50318`` scenario (10 spans of 60 m, the reference pantograph of the
standard) at one speed for a grid of ``solver.dt`` and ``wire.element_length`` around the
defaults (2e-4 s, 0.5 m), and a reference at a quarter of the default step and half the
default element length (5e-5 s, 0.25 m), the reference of issue 14. For each setting it
prints the figures of the EN 50318 table that the issue names (the 0-20 Hz standard
deviation, maximum and minimum of the contact force in the analysis section, and the
largest support uplift) with their deviation from the reference, in percent, and the wall
time of the run.

``--settings`` runs the listed settings instead of the grid, the first as the reference; for
example ``--settings 5e-5:0.125 2e-4:0.25 2e-4:0.125`` checks the present defaults (2e-4 s,
0.25 m) against their own reference of issue 14 (a quarter of the step, half the element).

Each run is one child process; ``--workers`` of them run at a time, so the wall times are
those of a machine with that many busy cores (on 2 cores, 2 workers slow each run by a few
per cent against one run alone). Not a timed test: the figures depend on the machine.
"""

from __future__ import annotations

import argparse
import json
import time
import warnings
from concurrent.futures import ProcessPoolExecutor
from typing import Any

#: (dt in s, element length in m); the first row is the reference.
GRID: list[tuple[float, float]] = [
    (5e-5, 0.25),
    (4e-4, 0.5),
    (2e-4, 0.5),
    (1e-4, 0.5),
    (2e-4, 1.0),
    (2e-4, 0.25),
    (1e-4, 0.25),
    (3e-4, 0.25),
    (4e-4, 0.25),
]
FIGURES = ("std", "max", "min", "uplift")


def run(args: tuple[float, float, float, bool]) -> dict[str, Any]:
    """One run in a child process: its EN 50318 figures and its wall time."""
    speed, dt, element_length, linearized = args
    warnings.simplefilter("ignore")
    import pantors
    from pantors.validation import analysis_section, evaluate

    overrides = {"solver.dt": dt, "wire.element_length": element_length}
    if linearized:
        overrides["solver.linearized"] = True
    config = pantors.build_config(speed, scenario="en50318", overrides=overrides)
    start = time.perf_counter()
    result = pantors.run_case(speed, "none", scenario="en50318", overrides=overrides)
    wall = time.perf_counter() - start
    figures = evaluate(result, analysis_section(config))
    simulated = float(result.channels["time"][-1] - result.channels["time"][0])
    return {
        "dt": dt,
        "element_length": element_length,
        "wall_s": wall,
        "simulated_s": simulated,
        **{k: figures[k] for k in FIGURES},
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--speed", type=float, default=300.0, help="km/h (default 300)")
    parser.add_argument("--workers", type=int, default=2, help="child processes at a time")
    parser.add_argument("--linearized", action="store_true", help="solver.linearized = true")
    parser.add_argument("--json", help="also write the rows as JSON to this file")
    parser.add_argument(
        "--settings",
        nargs="+",
        metavar="DT:H",
        help="run these (dt in s, element length in m) instead of the grid; first = reference",
    )
    args = parser.parse_args()
    grid = GRID
    if args.settings:
        try:
            grid = [(float(a), float(b)) for a, b in (s.split(":") for s in args.settings)]
        except ValueError:
            parser.error(f"--settings takes DT:H pairs such as 5e-5:0.125, got {args.settings}")
    jobs = [(args.speed, dt, h, args.linearized) for dt, h in grid]
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        rows = list(pool.map(run, jobs))
    ref = rows[0]
    mode = "linearized" if args.linearized else "nonlinear"
    print(
        f"EN 50318 case, {args.speed:g} km/h, {mode} mode; reference dt = {ref['dt']:g} s, "
        f"{ref['element_length']:g} m"
    )
    print()
    head = "| dt (s) | element (m) | " + " | ".join(f"{k} (dev. %)" for k in FIGURES)
    print(head + " | wall (s) | x real time |")
    print("|" + " ---: |" * (len(FIGURES) + 4))
    for row in rows:
        cells = []
        for k in FIGURES:
            value, r = row[k], ref[k]
            if value is None or r is None:
                cells.append("-")
            else:
                dev = 100.0 * (value - r) / abs(r)
                cells.append(f"{value:.3f} ({dev:+.2f})")
        rtf = row["simulated_s"] / row["wall_s"]
        print(
            f"| {row['dt']:g} | {row['element_length']:g} | "
            + " | ".join(cells)
            + f" | {row['wall_s']:.1f} | {rtf:.2f} |"
        )
    if args.json:
        with open(args.json, "x", encoding="utf-8") as fh:
            json.dump(rows, fh, indent=1)


if __name__ == "__main__":
    main()
