"""Throughput and overhead of the study engine (pantors.study); not a timed test.

Runs 20 equal cases (the paper's line, the same configuration but for the seed of the
car-body vibration, so each case has its own identity and the same cost) and prints:

* the time of a bare ``pantors.run_case`` per case (a plain loop), and of the metrics;
* the engine in this process (``workers=0``): per case, and its overhead over the bare
  run (metrics, the zarr write, the record, the log);
* cases per second on the local process pool with 1 and 2 workers, and the speed-up;
* with ``--dask``, the same on a ``dask.distributed.LocalCluster`` (loopback) with 1 and
  2 worker processes.

The issue's goals: 2 workers give at least 1.8x the rate of one, and the engine adds
under 5 % to a case of 1 s. Choose ``--duration`` so that one case takes about 1 s on
the machine. Numbers are only meaningful on an otherwise idle machine.

    python benchmarks/bench_study.py [--cases 20] [--duration 0.6] [--dask]
    python benchmarks/bench_study.py --scenario en50318 --cases 4 [--linearized]

With ``--scenario en50318`` the cases are a tolerance study of the EN 50318 catenary at
300 km/h (dropper-length errors of 5 mm std, one seed per case), and the last line gives the
engine's throughput per core in cases per hour.
"""

from __future__ import annotations

import argparse
import logging
import statistics
import tempfile
import time
import warnings
from pathlib import Path
from typing import Any

import pantors
import pantors.study as study
from pantors.metrics import summary


def _spec(
    cases: int,
    scenario: str,
    duration: float | None,
    element_length: float | None,
    linearized: bool,
) -> dict[str, Any]:
    overrides: dict[str, Any] = {"speed_kmh": 300.0, "solver.linearized": linearized}
    if duration is not None:
        overrides["duration"] = duration
    if element_length is not None:
        overrides["wire.element_length"] = element_length
    if scenario == "paper2013":
        key = "body_vibration.seed"
    else:
        # A tolerance study of the catenary: dropper-length errors of 5 mm (std), one seed
        # per case.
        key = "wire.irregularity.seed"
        overrides["wire.irregularity.dropper_length_std"] = 0.005
    return {
        "name": "bench",
        "base": {"scenario": scenario, "overrides": overrides},
        "grid": [{"key": key, "values": list(range(1, cases + 1))}],
    }


def _run(spec: dict[str, Any], tmp: Path, name: str, **kwargs: Any) -> tuple[float, float]:
    """Wall time of the whole run, and the steady rate between the first and last case."""
    out = tmp / f"{name}.zarr"
    stamps: list[float] = []
    start = time.perf_counter()
    report = study.run(
        spec,
        out,
        progress=False,
        on_case=lambda c, r: stamps.append(time.perf_counter()),
        **kwargs,
    )
    wall = time.perf_counter() - start
    if report.computed != len(spec["grid"][0]["values"]) or report.failed:
        raise SystemExit(f"{name}: {report}")
    steady = (len(stamps) - 1) / (stamps[-1] - stamps[0]) if len(stamps) > 1 else float("nan")
    return wall, steady


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=20)
    parser.add_argument("--scenario", choices=("paper2013", "en50318"), default="paper2013")
    parser.add_argument(
        "--duration",
        type=float,
        default=None,
        help="simulated s per case (default: 0.6 s on paper2013, the whole case on en50318)",
    )
    parser.add_argument(
        "--element-length", type=float, default=None, help="m (default: the scenario's)"
    )
    parser.add_argument("--linearized", action="store_true", help="solver.linearized = true")
    parser.add_argument("--dask", action="store_true", help="also on a LocalCluster")
    args = parser.parse_args()
    warnings.simplefilter("ignore")
    if args.duration is None and args.scenario == "paper2013":
        args.duration = 0.6
    spec = _spec(args.cases, args.scenario, args.duration, args.element_length, args.linearized)
    configs = [c.config for c in study.load_spec(spec).cases()]
    n = len(configs)

    summary(pantors.run_case(configs[0]["speed_kmh"], scenario=configs[0]))  # warm up
    bare, metric = [], []
    for config in configs:
        start = time.perf_counter()
        result = pantors.run_case(config["speed_kmh"], scenario=config)
        bare.append(time.perf_counter() - start)
        start = time.perf_counter()
        summary(result)
        metric.append(time.perf_counter() - start)
    t_bare = statistics.mean(bare)
    print(
        f"{n} equal cases: {args.scenario} at 300 km/h, duration {args.duration or 'whole'} s, "
        f"elements {args.element_length or 'default'} m, linearized {args.linearized}"
    )
    print(f"bare run_case:           {t_bare:.4f} s per case (min {min(bare):.4f})")
    print(f"metrics (summary):       {statistics.mean(metric):.4f} s per case")

    with tempfile.TemporaryDirectory() as name:
        tmp = Path(name)
        # warm up the imports of the engine (xarray, zarr) on a one-case study
        study.run(
            {**spec, "grid": [{"key": spec["grid"][0]["key"], "values": [0]}]},
            tmp / "warm.zarr",
            workers=0,
            progress=False,
        )
        serial = _run(spec, tmp, "serial", workers=0)[0] / n
        print(
            f"engine, in this process: {serial:.4f} s per case; overhead "
            f"{serial - t_bare:+.4f} s = {100 * (serial - t_bare) / t_bare:+.1f} % of a "
            "bare run"
        )
        rates = {}
        for workers in (1, 2):
            wall, steady = _run(spec, tmp, f"pool{workers}", workers=workers)
            rates[workers] = steady
            print(
                f"local pool, {workers} worker(s): {n / wall:.3f} cases/s overall "
                f"({wall:.2f} s with the start of the processes), {steady:.3f} cases/s "
                "from the first case to the last"
            )
        print(f"speed-up 2 vs 1 workers (local pool, steady): {rates[2] / rates[1]:.2f}x")
        print(f"throughput per core (1 worker, steady): {3600 * rates[1]:.0f} cases per hour")
        if args.dask:
            from distributed import Client, LocalCluster

            dask_rates = {}
            for workers in (1, 2):
                with (
                    LocalCluster(
                        n_workers=workers,
                        threads_per_worker=1,
                        processes=True,
                        host="127.0.0.1",
                        dashboard_address=None,
                        silence_logs=logging.ERROR,
                    ) as cluster,
                    Client(cluster) as client,
                ):
                    client.run(lambda: __import__("pantors.study.engine"))  # warm workers
                    wall, steady = _run(spec, tmp, f"dask{workers}", client=client)
                dask_rates[workers] = steady
                print(
                    f"dask LocalCluster, {workers} worker(s): {n / wall:.3f} cases/s "
                    f"overall ({wall:.2f} s), {steady:.3f} cases/s steady"
                )
            print(f"speed-up 2 vs 1 workers (dask, steady): {dask_rates[2] / dask_rates[1]:.2f}x")


if __name__ == "__main__":
    main()
