"""Speed and accuracy of the paper's case: nonlinear and linearized modes against a reference.

    python benchmarks/bench_paper_case.py [--speed 300] [--dt 1e-4] [--element-length 0.25]
        [--repeat 3] [--no-linearized] [--json out.json]

Runs the paper's case (scenario ``paper2013``: 2 spans, the 3-mass pantograph, the car-body
vibration, no control) at one speed, in one thread, three ways:

* **reference**: the same model converged in time, mesh and Newton tolerance: dt/4, half
  the element length, residual test 1e-10 and no increment test;
* **nonlinear**: the settings under test (default dt = 1e-4 s, 0.25 m elements, the default
  Newton tests);
* **linearized**: the same with ``solver.linearized = true`` (skipped if the core does not
  know the key, or with ``--no-linearized``).

It prints, for each, the wall time of ``run_case`` (best of ``--repeat``; the core's own
timer: model, static solves and time stepping), the speed in multiples of real time
(simulated s per wall s), the solver's work per step, and the contact force's mean, std,
max and contact-loss ratio, with the relative differences of std and max from the
reference (nonlinear) and from the nonlinear mode (linearized): issue 7's criteria are
>= 1x real time and 2 % for the nonlinear mode, >= 5x real time and 2 % on std for the
linearized mode. Needs the compiled extension (pip install .).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import warnings
from typing import Any

import numpy as np

import pantors
from pantors.errors import ConfigError

NONLINEAR_SPEED_MIN = 1.0  # issue 7: at least real time
LINEARIZED_SPEED_MIN = 5.0  # issue 7: at least 5x real time
STAT_TOLERANCE = 0.02  # issue 7: std and max within 2 %


def _run(speed: float, overrides: dict[str, Any], repeat: int) -> dict[str, Any]:
    best = None
    result = None
    for _ in range(repeat):
        result = pantors.run_case(speed, "none", overrides=overrides)
        wall = float(result.metadata["wall_time"])
        best = wall if best is None else min(best, wall)
    assert result is not None and best is not None
    force = np.asarray(result.contact_force)
    in_contact = np.asarray(result.in_contact)
    stats = result.stats
    steps = max(int(stats.get("steps", 0)), 1)
    sim = float(result.simulated_time)
    return {
        "overrides": overrides,
        "wall_s": best,
        "simulated_s": sim,
        "x_real_time": sim / best if best > 0 else float("inf"),
        "newton_per_step": stats.get("newton_iterations", 0) / steps,
        "residuals_per_step": stats.get("residual_evaluations", 0) / steps,
        "factorizations": int(stats.get("factorizations", 0)),
        "mean": float(force.mean()),
        "std": float(force.std()),
        "max": float(force.max()),
        "loss": float(np.mean(in_contact == 0)),
    }


def _rel(a: float, b: float) -> float:
    return (a - b) / b if b != 0 else float("nan")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--speed", type=float, default=300.0, help="km/h (default 300)")
    parser.add_argument("--dt", type=float, default=1e-4, help="time step, s (default 1e-4)")
    parser.add_argument("--element-length", type=float, default=0.25, help="m (default 0.25)")
    parser.add_argument("--repeat", type=int, default=3, help="runs per mode (best kept)")
    parser.add_argument("--no-linearized", action="store_true")
    parser.add_argument("--json", help="write the figures to this file")
    args = parser.parse_args(argv)
    if args.repeat < 1:
        parser.error("--repeat must be at least 1")
    warnings.simplefilter("ignore", pantors.PantorsWarning)

    base = {"solver.dt": args.dt, "wire.element_length": args.element_length}
    modes: dict[str, dict[str, Any]] = {
        "reference": {
            "solver.dt": args.dt / 4,
            "wire.element_length": args.element_length / 2,
            "solver.tolerance": 1e-10,
            "solver.increment_tolerance": 0.0,
        },
        "nonlinear": dict(base),
    }
    if not args.no_linearized:
        modes["linearized"] = {**base, "solver.linearized": True}

    print(
        f"pantors {pantors.__version__}, Python {platform.python_version()}, "
        f"{platform.machine()} with {os.cpu_count()} CPUs; paper2013 at {args.speed:g} km/h, "
        f"no control, best of {args.repeat}"
    )
    results: dict[str, dict[str, Any]] = {}
    for name, overrides in modes.items():
        try:
            results[name] = _run(args.speed, overrides, 1 if name == "reference" else args.repeat)
        except ConfigError as exc:
            print(f"{name}: skipped ({exc})")
    header = (
        f"{'mode':>10} {'wall s':>7} {'x real':>7} {'it/step':>7} {'res/step':>8} "
        f"{'mean N':>7} {'std N':>7} {'max N':>7} {'loss %':>6} {'d std':>7} {'d max':>7} "
        f"{'pass':>5}"
    )
    print(header)
    print("-" * len(header))
    ok = True
    for name, r in results.items():
        against = {"nonlinear": "reference", "linearized": "nonlinear"}.get(name)
        d_std = d_max = float("nan")
        verdict = ""
        if against in results:
            ref = results[against]
            d_std = _rel(r["std"], ref["std"])
            d_max = _rel(r["max"], ref["max"])
            if name == "nonlinear":
                passed = (
                    r["x_real_time"] >= NONLINEAR_SPEED_MIN
                    and abs(d_std) <= STAT_TOLERANCE
                    and abs(d_max) <= STAT_TOLERANCE
                )
            else:
                passed = r["x_real_time"] >= LINEARIZED_SPEED_MIN and abs(d_std) <= STAT_TOLERANCE
            r["compared_with"] = against
            r["rel_std"], r["rel_max"], r["pass"] = d_std, d_max, passed
            verdict = "yes" if passed else "NO"
            ok &= passed
        print(
            f"{name:>10} {r['wall_s']:>7.3f} {r['x_real_time']:>7.2f} {r['newton_per_step']:>7.2f} "
            f"{r['residuals_per_step']:>8.2f} {r['mean']:>7.3f} {r['std']:>7.3f} {r['max']:>7.2f} "
            f"{100 * r['loss']:>6.2f} {100 * d_std:>6.2f}% {100 * d_max:>6.2f}% {verdict:>5}"
        )
    print(
        "criteria: nonlinear >= 1x real time, std and max within 2 % of the reference; "
        "linearized >= 5x real time, std within 2 % of the nonlinear mode"
    )
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump({"speed_kmh": args.speed, "modes": results}, f, indent=2)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
