"""The modal model (``solver.modal``) against the linearized and nonlinear modes.

    python benchmarks/modal_accuracy.py [--scenario en50318|paper2013] [--cuts 20 40]
        [--element-length 0.5]

Runs the scenario at 300 km/h in the nonlinear mode, the linearized mode and the modal
model at each cut (Hz), one run at a time, and prints the wall time with the figures: for
``en50318`` those of the EN 50318 table (0-20 Hz std, max and min of the contact force in
the analysis section, largest support uplift, from ``pantors.validation.evaluate``); for
``paper2013`` the raw contact force's mean, std, max and min over the run. The tables of
docs/modal.md come from this script. Not a timed test: the figures depend on the machine.
"""

from __future__ import annotations

import argparse
import time
import warnings
from typing import Any

import numpy as np


def run(scenario: str, overrides: dict[str, Any]) -> tuple[float, dict[str, float], int]:
    """One run: wall time, figures and the number of modes."""
    import pantors
    from pantors.validation import analysis_section, evaluate

    start = time.perf_counter()
    result = pantors.run_case(300.0, "none", scenario=scenario, overrides=overrides)
    wall = time.perf_counter() - start
    if scenario == "en50318":
        config = pantors.build_config(300.0, scenario=scenario, overrides=overrides)
        f = evaluate(result, analysis_section(config))
        figures = {k: float(f[k]) for k in ("std", "max", "min", "uplift")}
    else:
        force = result.channels["contact_force"]
        figures = {
            "mean": float(force.mean()),
            "std": float(force.std()),
            "max": float(force.max()),
            "min": float(force.min()),
        }
    return wall, figures, int(result.stats.get("modes", 0))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenario", default="en50318", choices=["en50318", "paper2013"])
    parser.add_argument("--cuts", type=float, nargs="+", default=[20.0, 40.0], help="Hz")
    parser.add_argument("--element-length", type=float, help="m (default: the preset's)")
    args = parser.parse_args()
    warnings.simplefilter("ignore")
    rows: list[tuple[str, dict[str, Any]]] = [
        ("nonlinear", {}),
        ("linearized", {"solver.linearized": True}),
    ]
    if args.element_length is not None:
        for _, overrides in rows:
            overrides["wire.element_length"] = args.element_length
    for cut in args.cuts:
        modal: dict[str, Any] = {"solver.modal": True, "solver.modal_max_frequency": cut}
        if args.element_length is not None:
            modal["wire.element_length"] = args.element_length
        rows.append((f"modal, {cut:g} Hz", modal))
    ref = None
    for name, overrides in rows:
        wall, figures, modes = run(args.scenario, overrides)
        if ref is None:
            ref = figures
        cells = []
        for k, v in figures.items():
            r = ref[k]
            dev = 100.0 * (v - r) / abs(r) if r else float(np.nan)
            cells.append(f"{k} {v:.3f} ({dev:+.2f} %)")
        print(f"{name:>16} | modes {modes:5d} | {wall:7.2f} s | " + " | ".join(cells), flush=True)


if __name__ == "__main__":
    main()
