"""The outcome of a fit: :class:`IdentificationResult` and its plot, :func:`plot_fit`."""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .model import ComplexArray, FloatArray, _frf_unit, _param_names, _unit

if TYPE_CHECKING:
    from matplotlib.figure import Figure


@dataclass
class IdentificationResult:
    """The fitted chain and what the data say about it.

    Attributes:
        n_masses: the number of masses.
        parameters: fitted values by name (``m1`` strip ... ``c3`` frame-roof damper).
        std: standard uncertainty of each parameter (0 for fixed ones).
        relative_std: ``std / value`` (the std of the log parameter); inf when the data
            do not determine it at all.
        fixed: the parameters held at given values.
        poorly_determined: free parameters with ``relative_std > poor_threshold``, at
            the search bound, in a direction that the Jacobian does not see, or that
            differ between two minima that fit equally well.
        natural_frequencies_hz, damping_ratios: of the fitted chain (roof still), by
            frequency, with their standard uncertainties (delta method).
        real_poles: real (overdamped) poles, rad/s.
        rms_relative_error: weighted RMS of |H_fit - H_measured| / |H_fit|_smoothed over
            the fitted frequencies (the weights are the coherence weights, if any).
        noise_rms_relative_error: what the H1 random error alone gives (coherence and
            number of averages known), for comparison.
        time_rms_relative_error: ``method="time"``: RMS of the time-domain residual
            relative to the response RMS.
        singular_values: of the weighted Jacobian in log parameters; their ratio is
            ``condition_number``.
        notes: what the fit assumed and found (scale, convergence, identifiability).
        frequencies, measured, fitted, weights, coherence: the data and the fit.
    """

    n_masses: int
    input: str
    output: str | int
    kind: str
    method: str
    parameters: dict[str, float]
    std: dict[str, float]
    relative_std: dict[str, float]
    fixed: tuple[str, ...]
    poorly_determined: tuple[str, ...]
    poor_threshold: float
    natural_frequencies_hz: FloatArray
    natural_frequencies_std: FloatArray
    damping_ratios: FloatArray
    damping_ratios_std: FloatArray
    real_poles: FloatArray
    rms_relative_error: float
    singular_values: FloatArray
    condition_number: float
    frequencies: FloatArray
    measured: ComplexArray
    fitted: ComplexArray
    weights: FloatArray
    coherence: FloatArray | None
    converged: bool
    n_starts: int
    nfev: int
    message: str
    static_force: float = 54.0
    aero_coefficient: float = 0.0
    time_rms_relative_error: float | None = None
    noise_rms_relative_error: float | None = None
    notes: list[str] = field(default_factory=list)
    covariance: FloatArray | None = None

    @property
    def vector(self) -> FloatArray:
        return np.array([self.parameters[k] for k in _param_names(self.n_masses)])

    @property
    def masses(self) -> list[float]:
        return [self.parameters[f"m{i + 1}"] for i in range(self.n_masses)]

    @property
    def stiffnesses(self) -> list[float]:
        return [self.parameters[f"k{i + 1}"] for i in range(self.n_masses)]

    @property
    def dampings(self) -> list[float]:
        return [self.parameters[f"c{i + 1}"] for i in range(self.n_masses)]

    @property
    def well_determined(self) -> tuple[str, ...]:
        """Free parameters that the data determine (relative std within the threshold)."""
        return tuple(
            k for k in self.parameters if k not in self.fixed and k not in self.poorly_determined
        )

    @property
    def pantograph(self) -> dict[str, Any]:
        """The ``[pantograph]`` section: ``run_case(..., overrides={"pantograph": r.pantograph})``.

        ``static_force`` and ``aero_coefficient`` are not identified by a dynamic test:
        they are those of the starting model (54 N and 0 by default), or as given.
        """
        return {
            "masses": self.masses,
            "stiffnesses": self.stiffnesses,
            "dampings": self.dampings,
            "static_force": float(self.static_force),
            "aero_coefficient": float(self.aero_coefficient),
        }

    def overrides(self) -> dict[str, Any]:
        """The section as dotted overrides (``{"pantograph.masses": [...], ...}``)."""
        return {f"pantograph.{k}": v for k, v in self.pantograph.items()}

    def to_toml(self, path: str | os.PathLike[str]) -> Path:
        """Write the ``[pantograph]`` section (a scenario file for ``run_case``)."""
        from ..config import to_toml

        path = Path(path)
        header = "".join(f"# {line}\n" for line in self.summary().splitlines())
        path.write_text(header + "\n" + to_toml({"pantograph": self.pantograph}), "utf-8")
        return path

    def summary(self) -> str:
        """A text report: parameters with uncertainties, modes, fit quality, notes."""
        what = (
            "roof motion"
            if self.input == "base"
            else ("force at the strip" if self.input == "force_strip" else "force at the frame")
        )
        unit = _frf_unit(self.input, self.kind)
        lines = [
            f"pantograph identification: {self.n_masses} masses, {what} -> {self.output} "
            f"({'transmissibility' if self.input == 'base' else self.kind}, {unit}), "
            f"method {self.method}",
            f"  data: {self.frequencies.size} frequencies, {self.frequencies[0]:.4g}-"
            f"{self.frequencies[-1]:.4g} Hz"
            + (", coherence-weighted" if self.coherence is not None else ""),
            f"  fit: RMS relative error {100 * self.rms_relative_error:.2f} %"
            + (
                f" (noise alone: {100 * self.noise_rms_relative_error:.2f} %)"
                if self.noise_rms_relative_error is not None
                else ""
            )
            + (
                f" (time series: {100 * self.time_rms_relative_error:.2f} % of the response RMS)"
                if self.time_rms_relative_error is not None
                else ""
            )
            + f", {self.nfev} evaluations, {self.n_starts} start(s), "
            + ("converged" if self.converged else "NOT converged"),
            f"  {'parameter':<14}{'value':>12}{'std':>12}{'rel. std':>10}",
        ]
        for name, value in self.parameters.items():
            label = f"{name} ({_unit(name)})"
            if name in self.fixed:
                lines.append(f"  {label:<14}{value:>12.5g}{'fixed':>12}")
                continue
            rel = self.relative_std[name]
            rel_text = f"{100 * rel:.2f} %" if math.isfinite(rel) and rel < 10 else "> 1000 %"
            flag = "  poorly determined" if name in self.poorly_determined else ""
            lines.append(f"  {label:<14}{value:>12.5g}{self.std[name]:>12.3g}{rel_text:>10}{flag}")
        modes = ", ".join(
            f"{f:.4g} Hz (zeta {z:.3g})"
            for f, z in zip(self.natural_frequencies_hz, self.damping_ratios, strict=True)
        )
        lines.append(f"  modes: {modes or 'none'}")
        if self.real_poles.size:
            lines.append("  real poles (rad/s): " + ", ".join(f"{r:.4g}" for r in self.real_poles))
        pct = f"{100 * self.poor_threshold:g} %"
        if self.poorly_determined:
            lines.append(
                f"  poorly determined (relative std > {pct}): {', '.join(self.poorly_determined)}"
            )
        else:
            lines.append(f"  every free parameter is determined within {pct} (1 std)")
        lines += [f"  note: {note}" for note in self.notes]
        return "\n".join(lines)

    def plot(self, path: str | os.PathLike[str] | None = None) -> Figure:
        """Measured against fitted FRF (see :func:`plot_fit`)."""
        return plot_fit(self, path)


def plot_fit(result: IdentificationResult, path: str | os.PathLike[str] | None = None) -> Figure:
    """Magnitude and phase of the measured and the fitted FRF (and the coherence)."""
    from matplotlib.figure import Figure

    rows = 3 if result.coherence is not None else 2
    ratios = [3.0, 2.0, 1.2][:rows]
    fig = Figure(figsize=(8.0, 1.25 * sum(ratios) + 0.8), layout="constrained")
    axes = fig.subplots(rows, 1, sharex=True, gridspec_kw={"height_ratios": ratios})
    f = result.frequencies
    unit = _frf_unit(result.input, result.kind)
    mag, phase = axes[0], axes[1]
    mag.loglog(f, np.abs(result.measured), ".", ms=3, color="0.45", label="measured")
    mag.loglog(f, np.abs(result.fitted), "-", color="tab:red", lw=1.4, label="fitted chain")
    mag.set_ylabel(f"|H| ({unit})")
    mag.legend(loc="best")
    title = (
        f"{result.n_masses}-mass chain, {result.input} -> {result.output}: RMS relative "
        f"error {100 * result.rms_relative_error:.1f} %"
    )
    mag.set_title(title, fontsize=10)
    phase.semilogx(f, np.degrees(np.angle(result.measured)), ".", ms=3, color="0.45")
    phase.semilogx(f, np.degrees(np.angle(result.fitted)), "-", color="tab:red", lw=1.4)
    phase.set_ylabel("phase (deg)")
    phase.set_yticks([-180, -90, 0, 90, 180])
    for fn in result.natural_frequencies_hz:
        if f[0] <= fn <= f[-1]:
            for ax in axes:
                ax.axvline(fn, color="tab:blue", lw=0.6, ls=":")
    if result.coherence is not None:
        axes[2].semilogx(f, result.coherence, "-", color="0.3", lw=0.9)
        axes[2].set_ylabel("coherence")
        axes[2].set_ylim(0, 1.05)
    axes[-1].set_xlabel("frequency (Hz)")
    for ax in axes:
        ax.grid(True, which="both", lw=0.3, alpha=0.5)
    if path is not None:
        fig.savefig(os.fspath(path), dpi=120)
    return fig
