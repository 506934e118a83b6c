"""The study of Abdullah et al. (2013): CF and contact loss with and without VC control.

Runs each speed with the passive pantograph ("none") and with vibration cancellation
("vc") through the study engine (one process per core; the cases are kept in
``OUT/paper_study/cases.zarr``, so an interrupted run resumes), writes the study's own
figures and tables into ``OUT/paper_study/`` and the cost function per speed as
``OUT/paper_study.png``. The engine's worker processes import this script again
(``spawn``), so its work is under ``if __name__ == "__main__":``.

    python examples/paper_study.py            # 100-400 km/h, the whole 100 m line
    python examples/paper_study.py --quick    # 2 speeds, the first 20 m
"""

from __future__ import annotations

from _common import parse_args

from pantors.paper import DEFAULT_SPEEDS, run_study
from pantors.plotting import plot_metric_by_speed


def main() -> None:
    args = parse_args(__doc__.splitlines()[0])
    # The quick form: two speeds, and the contact point stops at x = 20 m (of 100 m).
    speeds = (100.0, 300.0) if args.quick else DEFAULT_SPEEDS
    overrides = {"x_end": 20.0} if args.quick else {}

    study = run_study(
        args.out / "paper_study",
        speeds=speeds,
        controls=("none", "vc"),  # f1V and f1VC of the paper
        overrides=overrides,
        progress=False,
    )
    print((study.out / "results.md").read_text(encoding="utf-8"))

    # Every row of study.rows is one (input, speed, control) case with its metrics; the study
    # runs the preset's realistic body input ("default") and the paper's stress input.
    cf = {
        control: [
            row["cf_Nm"]
            for row in study.rows
            if row["control"] == control and row["input"] == "default"
        ]
        for control in ("none", "vc")
    }
    plot_metric_by_speed(
        sorted(speeds),
        cf,
        ylabel="CF (N m)",
        title="Cost function CF (eq. 2) per speed" + (" (quick: first 20 m)" if args.quick else ""),
        path=args.out / "paper_study.png",
    )
    print(f"figure: {args.out / 'paper_study.png'}")


if __name__ == "__main__":
    main()
