"""Wall time and real-time factor of pantors.run_case per speed.

    python benchmarks/bench_run_case.py [--speeds 100 200 300 400] [--repeat 3]
        [--control none] [--scenario paper2013] [--set solver.dt=5e-5 ...]

For each speed it runs the case ``--repeat`` times in this process (one thread) and
prints the best and median wall time, the simulated time, the speed in multiples of real
time (simulated time divided by the best wall time: above 1 is faster than real time) and
the solver's work counters of the last run. Needs the compiled extension (pip install .).
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import time
import warnings

import pantors
from pantors.config import parse_assignment


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--speeds", type=float, nargs="+", default=[100.0, 200.0, 300.0, 400.0])
    parser.add_argument("--repeat", type=int, default=3, help="runs per speed (default 3)")
    parser.add_argument("--control", default="none")
    parser.add_argument("--scenario", default="paper2013")
    parser.add_argument("--set", dest="overrides", action="append", default=[])
    args = parser.parse_args(argv)
    if args.repeat < 1:
        parser.error("--repeat must be at least 1")
    overrides = dict(parse_assignment(text) for text in args.overrides)

    print(
        f"pantors {pantors.__version__}, Python {platform.python_version()}, "
        f"{platform.machine()} with {os.cpu_count()} CPUs; control {args.control!r}, "
        f"scenario {args.scenario}, overrides {overrides or 'none'}, {args.repeat} runs each"
    )
    header = (
        f"{'speed km/h':>10} {'sim s':>7} {'wall best s':>11} {'wall median s':>13} "
        f"{'x real':>7} {'steps':>7} {'Newton it':>9} {'it/step':>7} {'factor.':>7} {'dofs':>6}"
    )
    print(header)
    print("-" * len(header))
    warnings.simplefilter("ignore", pantors.PantorsWarning)
    for speed in args.speeds:
        walls: list[float] = []
        result = None
        for _ in range(args.repeat):
            start = time.perf_counter()
            result = pantors.run_case(
                speed, args.control, scenario=args.scenario, overrides=overrides
            )
            walls.append(time.perf_counter() - start)
        assert result is not None
        stats = result.stats
        sim = result.simulated_time
        best = min(walls)
        steps = stats.get("steps", 0)
        iterations = stats.get("newton_iterations", 0)
        print(
            f"{speed:>10g} {sim:>7.3f} {best:>11.3f} {statistics.median(walls):>13.3f} "
            f"{sim / best if best > 0 else float('inf'):>7.3f} {steps:>7d} {iterations:>9d} "
            f"{iterations / steps if steps else float('nan'):>7.2f} "
            f"{stats.get('factorizations', 0):>7d} {result.metadata.get('n_dofs', 0):>6d}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
