"""Side by side: the wall time and the results of two builds of pantors, interleaved.

    python benchmarks/compare_builds.py OLD_DIR NEW_DIR [--reps 3] [CASE ...]

``OLD_DIR`` and ``NEW_DIR`` each hold a ``pantors`` package with its compiled
``_core.abi3.so`` (for example a copy of ``python/pantors`` of each commit with the release
``lib_core.so`` of that commit copied in). Every run is a fresh process on one thread; the
order alternates (old, new, new, old, ...) so that a neighbour's load falls on both builds.
Printed per case: the minimum wall time of ``run_case`` of each build, their ratio, all the
times, and the largest difference of any channel between the builds (0 = bit-identical).
CASE is one of paper_nonlinear, paper_linearized, en50318_nonlinear, en50318_linearized
(default: all), each at 300 km/h.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

CASES = {
    "paper_nonlinear": ("paper2013", {}),
    "paper_linearized": ("paper2013", {"solver.linearized": True}),
    "en50318_nonlinear": ("en50318", {}),
    "en50318_linearized": ("en50318", {"solver.linearized": True}),
}

_RUN = r"""
import json, sys, time
import numpy as np
import pantors
scenario, overrides, out = sys.argv[1], json.loads(sys.argv[2]), sys.argv[3]
start = time.perf_counter()
result = pantors.run_case(300.0, scenario=scenario, overrides=overrides)
wall = time.perf_counter() - start
np.savez(out, **{k: np.asarray(v) for k, v in result.channels.items()})
print(json.dumps({"wall": wall}))
"""


def _run(path: str, scenario: str, overrides: dict[str, object], out: Path) -> float:
    env = dict(os.environ, PYTHONPATH=path, RAYON_NUM_THREADS="1", OMP_NUM_THREADS="1")
    proc = subprocess.run(
        [sys.executable, "-c", _RUN, scenario, json.dumps(overrides), str(out)],
        env=env,
        capture_output=True,
        text=True,
        check=False,
    )
    if proc.returncode:
        raise SystemExit(proc.stderr[-2000:])
    return float(json.loads(proc.stdout.strip().splitlines()[-1])["wall"])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("old")
    parser.add_argument("new")
    parser.add_argument("cases", nargs="*", help=f"of {', '.join(CASES)} (default: all)")
    parser.add_argument("--reps", type=int, default=3)
    args = parser.parse_args()
    unknown = [c for c in args.cases if c not in CASES]
    if unknown:
        parser.error(f"unknown case {unknown[0]!r}: one of {', '.join(CASES)}")
    with tempfile.TemporaryDirectory() as name:
        tmp = Path(name)
        for case in args.cases or list(CASES):
            scenario, overrides = CASES[case]
            times: dict[str, list[float]] = {"old": [], "new": []}
            for i in range(args.reps):
                order = [("old", args.old), ("new", args.new)]
                for tag, path in order if i % 2 == 0 else order[::-1]:
                    times[tag].append(_run(path, scenario, overrides, tmp / f"{tag}.npz"))
            a, b = np.load(tmp / "old.npz"), np.load(tmp / "new.npz")
            diff = max(
                (float(np.max(np.abs(a[k] - b[k]))) for k in a.files if k in b.files and a[k].size),
                default=0.0,
            )
            old, new = min(times["old"]), min(times["new"])
            print(
                f"{case:20s} old {old:8.3f} s  new {new:8.3f} s  new/old {new / old:6.3f}  "
                f"old {[round(t, 3) for t in times['old']]} new "
                f"{[round(t, 3) for t in times['new']]}  max|diff| {diff:.3e}",
                flush=True,
            )


if __name__ == "__main__":
    main()
