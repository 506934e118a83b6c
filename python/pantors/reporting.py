"""What a line engineer reads from one run, as one structured report: :func:`report`.

``pantors.report(r)`` evaluates a :class:`~pantors.result.CaseResult` over its default
section (:mod:`pantors.sections`) and returns a :class:`CaseReport`:

* the cost function three ways: eq. (2) of the paper (0.02 s samples), its spread over the
  phases of the sampling grid, and the CF on every output sample; the share of the latter
  that lies in the run-in and run-out zones; any :class:`~pantors.errors.AliasingWarning`
  text;
* the contact-force statistics (0-20 Hz), the statistics in the 0-5 Hz and 5-20 Hz bands,
  the Welch PSD and its largest peaks;
* the uplift at every support and holder (steady arm and dropper of a catenary);
* the holder or dropper force extremes and slack counts;
* the EN 50367-style checks (:func:`en50367_checks`).

``report.to_markdown()`` is the table that ``pantors run --report`` prints.

**EN 50367-style checks.** EN 50367 (Railway applications - Current collection systems -
Technical criteria for the interaction between pantograph and overhead line) and the TSI
Energy (Regulation (EU) 1301/2014, 4.2.11 "Mean contact force", 4.2.12 "Dynamic behaviour
and quality of current collection") judge a pantograph on a line by:

* the mean contact force against the target curve for AC lines,
  F_m(v) = 0.00047 v^2 + 90 N (v in km/h): :data:`EN50367_AC_TARGET`. The text of the
  standard was not available to us; the curve is the one the TSI and EN 50367 give for AC
  systems as it is commonly quoted (we could not retrieve a public copy to check the
  coefficients against). The tolerance of the comparison, +/- 10 %, is a pantors choice
  and a parameter;
* the standard deviation sigma <= 0.3 F_m, with F_m the mean force of the run (a limit
  quoted, e.g., in the summary of IEC 62846 at https://tnlab.org/en/iec-62846-... :
  "Standard deviation of contact force sigma_F <= 0.3 x F_m");
* the statistical minimum F_m - 3 sigma > 0;
* the share of contact loss, against 0.1 % (the arcing limit NQ of AC high-speed lines,
  with simulated contact loss as its proxy; a pantors choice and a parameter).

The paper's pantograph presses with 54 N, far below the AC target (132 N at 300 km/h):
its runs fail the first check by design; the check says how far they are from it.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from .metrics import (
    BandStatistics,
    ForcePSD,
    ForceStatistics,
    HolderForces,
    PhaseSpread,
    Section,
    SignalLike,
    Uplift,
    _aliases,
    _cost_function_full_in_zones,
    _prepare,
    _speed,
    _window,
    band_statistics,
    contact_force_psd,
    contact_loss_ratio,
    cost_function,
    cost_function_full,
    cost_function_phase_spread,
    holder_forces,
    statistics,
    uplift,
)
from .result import CaseResult
from .sections import EndZones, end_zones

__all__ = [
    "EN50367_AC_TARGET",
    "CaseReport",
    "Check",
    "en50367_checks",
    "en50367_target_force",
    "report",
]

#: F_m(v) = a v^2 + b (v in km/h, F_m in N): the mean-force target curve for AC lines of
#: EN 50367 / TSI Energy 4.2.11, (a, b) = (0.00047, 90.0). See the module docstring.
EN50367_AC_TARGET: tuple[float, float] = (0.00047, 90.0)
#: sigma <= SIGMA_RATIO * F_m.
SIGMA_RATIO = 0.3


def en50367_target_force(
    speed_kmh: float, target: tuple[float, float] = EN50367_AC_TARGET
) -> float:
    """Target mean contact force F_m = a v^2 + b, N, at ``speed_kmh`` (km/h)."""
    a, b = target
    return a * float(speed_kmh) ** 2 + b


@dataclass(frozen=True)
class Check:
    """One EN 50367-style check: a measured value against its limit."""

    name: str
    value: float
    limit: str
    unit: str
    passed: bool
    note: str = ""

    def as_dict(self) -> dict[str, Any]:
        """The check as a plain dictionary."""
        return asdict(self)


def en50367_checks(
    data: SignalLike,
    section: Section = None,
    *,
    lowpass_hz: float | None = 20.0,
    target: tuple[float, float] = EN50367_AC_TARGET,
    mean_tolerance: float = 0.10,
    contact_loss_limit_percent: float = 0.1,
) -> list[Check]:
    """The EN 50367-style checks of one run (see the module docstring).

    Args:
        data: a CaseResult, or arrays with ``speed_kmh``.
        section: the evaluated section (default: the run's default section).
        lowpass_hz: filter of the force statistics (20 Hz: the standards' 0-20 Hz band).
        target: coefficients (a, b) of the target curve F_m = a v^2 + b.
        mean_tolerance: accepted relative deviation of the mean from the target.
        contact_loss_limit_percent: accepted share of contact loss, %.

    Returns:
        Four checks: mean against target, sigma <= 0.3 F_m, F_m - 3 sigma > 0, contact
        loss.
    """
    sig, _ = _prepare(data, section)
    v_kmh = 3.6 * _speed(sig, "en50367_checks")
    stats = statistics(data, section=section, lowpass_hz=lowpass_hz)
    loss = 100.0 * contact_loss_ratio(data, section=section)
    fm_target = en50367_target_force(v_kmh, target)
    deviation = (stats.mean - fm_target) / fm_target
    return [
        Check(
            name="mean contact force F_m against the target curve",
            value=stats.mean,
            limit=(
                f"{fm_target:.1f} N +/- {100 * mean_tolerance:g} % "
                f"({target[0]:g} v^2 + {target[1]:g} N at {v_kmh:g} km/h)"
            ),
            unit="N",
            passed=abs(deviation) <= mean_tolerance,
            note=f"{100 * deviation:+.1f} % from the target",
        ),
        Check(
            name="standard deviation sigma <= 0.3 F_m",
            value=stats.std,
            limit=f"<= {SIGMA_RATIO * stats.mean:.1f} N (0.3 x {stats.mean:.1f} N)",
            unit="N",
            passed=stats.std <= SIGMA_RATIO * stats.mean,
            note=f"sigma / F_m = {stats.std / stats.mean:.3f}" if stats.mean else "",
        ),
        Check(
            name="statistical minimum F_m - 3 sigma > 0",
            value=stats.mean_minus_3sigma,
            limit="> 0 N",
            unit="N",
            passed=stats.mean_minus_3sigma > 0,
        ),
        Check(
            name="contact loss",
            value=loss,
            limit=f"<= {contact_loss_limit_percent:g} %",
            unit="%",
            passed=loss <= contact_loss_limit_percent,
            note="share of the evaluated time with zero contact force (raw force)",
        ),
    ]


@dataclass(eq=False)
class CaseReport:
    """The evaluation of one run (see the module docstring). Forces in N, lengths in m."""

    speed_kmh: float
    control: str
    scenario: str
    section: tuple[float, float] | None
    zones: EndZones | None
    f_nominal: float
    sample_interval: float
    lowpass_hz: float | None
    cf: float
    cf_full: float
    cf_phase: PhaseSpread
    cf_full_in_zones: float | None
    aliasing: list[str]
    statistics: ForceStatistics
    contact_loss_ratio: float
    bands: list[BandStatistics]
    psd: ForcePSD
    uplift: Uplift
    holders: HolderForces | None
    checks: list[Check]
    warnings: list[str] = field(default_factory=list)

    @property
    def contact_loss_percent(self) -> float:
        """The contact-loss share in percent (``contact_loss_ratio`` is a fraction)."""
        return 100.0 * self.contact_loss_ratio

    def psd_peaks(self, n: int = 3, f_max: float = 50.0) -> list[tuple[float, float]]:
        """The ``n`` largest local maxima of the PSD below ``f_max``: (Hz, N^2/Hz)."""
        f, p = self.psd.frequency, self.psd.psd
        inner = np.nonzero((p[1:-1] > p[:-2]) & (p[1:-1] >= p[2:]) & (f[1:-1] <= f_max))[0] + 1
        best = sorted(inner, key=lambda i: -p[i])[:n]
        return [(float(f[i]), float(p[i])) for i in sorted(best)]

    def as_dict(self) -> dict[str, Any]:
        """Everything as plain Python values (JSON-ready; arrays become lists)."""
        holders = None
        if self.holders is not None:
            h = self.holders
            holders = {
                "positions": h.positions.tolist(),
                "static": h.static.tolist(),
                "max": h.max.tolist(),
                "min": h.min.tolist(),
                "slack_samples": h.slack_samples.tolist(),
                "slack_events": h.slack_events.tolist(),
                "slack_fraction": h.slack_fraction.tolist(),
                "threshold": h.threshold,
            }
        return {
            "speed_kmh": self.speed_kmh,
            "control": self.control,
            "scenario": self.scenario,
            "section": None if self.section is None else list(self.section),
            "zones": None if self.zones is None else self.zones.as_dict(),
            "f_nominal": self.f_nominal,
            "sample_interval": self.sample_interval,
            "lowpass_hz": self.lowpass_hz,
            "cf": self.cf,
            "cf_full": self.cf_full,
            "cf_phase": self.cf_phase.as_dict(),
            "cf_full_in_zones": self.cf_full_in_zones,
            "aliasing": list(self.aliasing),
            "statistics": self.statistics.as_dict(),
            "contact_loss_ratio": self.contact_loss_ratio,
            "contact_loss_percent": self.contact_loss_percent,
            "bands": [b.as_dict() for b in self.bands],
            "psd": {
                "frequency": self.psd.frequency.tolist(),
                "psd": self.psd.psd.tolist(),
                "nperseg": self.psd.nperseg,
                "fs": self.psd.fs,
                "peaks": [list(p) for p in self.psd_peaks()],
            },
            "uplift": {
                "support_positions": self.uplift.support_positions.tolist(),
                "support_max": self.uplift.support_max.tolist(),
                "holder_positions": self.uplift.holder_positions.tolist(),
                "holder_max": self.uplift.holder_max.tolist(),
            },
            "holders": holders,
            "checks": [c.as_dict() for c in self.checks],
            "warnings": list(self.warnings),
        }

    def to_markdown(self) -> str:
        """The report as Markdown tables."""
        where = (
            "the whole run"
            if self.section is None
            else f"{self.section[0]:g}-{self.section[1]:g} m"
        )
        filt = "raw" if self.lowpass_hz is None else f"0-{self.lowpass_hz:g} Hz"
        lines = [
            f"## pantors report: {self.speed_kmh:g} km/h, control {self.control!r}, "
            f"scenario {self.scenario}",
            "",
            f"Evaluated section: {where}.",
        ]
        if self.zones is not None:
            parts = []
            for name, zone in (("run-in", self.zones.run_in), ("run-out", self.zones.run_out)):
                if zone is not None:
                    parts.append(f"{name} {zone[0]:g}-{zone[1]:g} m")
            lines.append(f"End zones ({self.zones.rule}): " + ", ".join(parts) + ".")
        ph = self.cf_phase
        lines += [
            "",
            "### Cost function (|f - f_N| over distance)",
            "",
            "| figure | value (N m) |",
            "| --- | ---: |",
            f"| eq. (2), {self.sample_interval:g} s samples from the section start "
            f"| {self.cf:.1f} |",
            f"| eq. (2) over its {len(ph.phases)} sampling phases: min / mean / max "
            f"| {ph.minimum:.1f} / {ph.mean:.1f} / {ph.maximum:.1f} |",
            f"| every output sample (robust) | {self.cf_full:.1f} |",
        ]
        if self.cf_full_in_zones is not None and self.cf_full:
            lines.append(
                f"| ... of which in the end zones | {self.cf_full_in_zones:.1f} "
                f"({100 * self.cf_full_in_zones / self.cf_full:.0f} %) |"
            )
        lines.append(f"\nf_N = {self.f_nominal:g} N.")
        lines += [f"\n**Aliasing:** {text}" for text in self.aliasing]
        s = self.statistics
        lines += [
            "",
            f"### Contact force ({filt})",
            "",
            "| mean | std | max | min | mean + 3 sigma | mean - 3 sigma | contact loss |",
            "| ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
            f"| {s.mean:.1f} N | {s.std:.1f} N | {s.max:.1f} N | {s.min:.1f} N "
            f"| {s.mean_plus_3sigma:.1f} N | {s.mean_minus_3sigma:.1f} N "
            f"| {self.contact_loss_percent:.2f} % ({self.contact_loss_ratio:.4f}) |",
            "",
            "| band | mean (N) | std (N) | max (N) | min (N) | PSD rms, detrended (N) |",
            "| --- | ---: | ---: | ---: | ---: | ---: |",
        ]
        for b in self.bands:
            rms = self.psd.band_rms(b.low_hz, b.high_hz)
            lines.append(
                f"| {b.low_hz:g}-{b.high_hz:g} Hz | {b.mean:.1f} | {b.std:.2f} | {b.max:.1f} "
                f"| {b.min:.1f} | {rms:.2f} |"
            )
        peaks = ", ".join(f"{f:.1f} Hz ({p:.3g} N^2/Hz)" for f, p in self.psd_peaks())
        lines.append(
            f"\nPSD (Welch, {self.psd.nperseg} samples per segment, resolution "
            f"{self.psd.fs / self.psd.nperseg:.2g} Hz): largest peaks {peaks or '-'}."
        )
        lines += ["", "### Uplift (largest upward displacement, mm)", ""]
        up = self.uplift
        if up.support_positions.size or up.holder_positions.size:
            lines += [
                "| at | positions (m) | largest (mm) | where (m) |",
                "| --- | --- | ---: | ---: |",
            ]
            for label, pos, val in (
                ("supports / steady arms", up.support_positions, up.support_max),
                ("holders / droppers", up.holder_positions, up.holder_max),
            ):
                if pos.size:
                    k = int(np.argmax(val))
                    lines.append(
                        f"| {label} | {pos.size} points, {pos[0]:g}-{pos[-1]:g} "
                        f"| {1e3 * val[k]:.2f} | {pos[k]:g} |"
                    )
            if up.support_positions.size:
                lines.append(
                    "\nPer support (mm): "
                    + ", ".join(
                        f"{x:g} m: {1e3 * u:.2f}"
                        for x, u in zip(up.support_positions, up.support_max, strict=True)
                    )
                    + "."
                )
        else:
            lines.append("No support or holder in the section.")
        h = self.holders
        lines += ["", "### Holder / dropper forces", ""]
        if h is None or not h.positions.size:
            lines.append("Not recorded (the core predates the holder_force channel).")
        else:
            kmax, kmin = int(np.argmax(h.max)), int(np.argmin(h.min))
            lines += [
                "| largest force | smallest force | static range | slack holders "
                "| slack episodes |",
                "| ---: | ---: | ---: | ---: | ---: |",
                f"| {h.max[kmax]:.1f} N at {h.positions[kmax]:g} m "
                f"| {h.min[kmin]:.1f} N at {h.positions[kmin]:g} m "
                f"| {np.min(h.static):.1f}-{np.max(h.static):.1f} N "
                f"| {h.n_slack_holders} of {h.positions.size} | {h.total_slack_events} |",
                "",
                f"Slack: force <= {h.threshold:g} N (a holder that carries compression counts "
                "while in compression).",
            ]
        lines += [
            "",
            "### EN 50367-style checks",
            "",
            "| check | value | limit | result | note |",
            "| --- | ---: | --- | :---: | --- |",
        ]
        for c in self.checks:
            lines.append(
                f"| {c.name} | {c.value:.2f} {c.unit} | {c.limit} "
                f"| {'pass' if c.passed else 'FAIL'} | {c.note} |"
            )
        lines += [f"\n- warning: {w}" for w in self.warnings]
        return "\n".join(lines) + "\n"


def report(
    data: CaseResult,
    *,
    section: Section = None,
    f_nominal: float | None = None,
    sample_interval: float = 0.02,
    lowpass_hz: float | None = 20.0,
    bands: tuple[tuple[float, float], ...] = ((0.0, 5.0), (5.0, 20.0)),
    target: tuple[float, float] = EN50367_AC_TARGET,
    mean_tolerance: float = 0.10,
    contact_loss_limit_percent: float = 0.1,
) -> CaseReport:
    """Evaluate one run: CF three ways, statistics, bands, PSD, uplift, holders, checks.

    Args:
        data: the run.
        section: ``(x_from, x_to)`` in metres, ``"whole"``, or None (default section).
        f_nominal: nominal force of the CF, N (default: the run's
            ``pantograph.static_force``, 54 N in the paper's case).
        sample_interval: dt of eq. (2), s.
        lowpass_hz: filter of the statistics, Hz (None or 0: raw force).
        bands: frequency bands of :func:`pantors.metrics.band_statistics`, Hz.
        target, mean_tolerance, contact_loss_limit_percent: see :func:`en50367_checks`.
    """
    if not isinstance(data, CaseResult):
        raise TypeError(f"report() takes a CaseResult, got {type(data).__name__}")
    if f_nominal is None:
        f_nominal = float(data.params.get("pantograph", {}).get("static_force", 54.0))
    sig, resolved = _prepare(data, section)
    evaluated: Section = "whole" if resolved is None else resolved
    t_a, t_b = _window(sig, resolved)
    v = _speed(sig, "report")
    zones = end_zones(data)
    cf_full = cost_function_full(data, f_nominal, evaluated)
    in_zones = _cost_function_full_in_zones(data, f_nominal, zones, resolved)
    cutoff = None if lowpass_hz is None or lowpass_hz == 0 else lowpass_hz
    return CaseReport(
        speed_kmh=data.speed_kmh,
        control=data.control,
        scenario=str(data.metadata.get("scenario", "?")),
        section=resolved,
        zones=zones,
        f_nominal=f_nominal,
        sample_interval=sample_interval,
        lowpass_hz=cutoff,
        cf=cost_function(data, f_nominal, sample_interval, evaluated, warn=False),
        cf_full=cf_full,
        cf_phase=cost_function_phase_spread(data, f_nominal, sample_interval, evaluated),
        cf_full_in_zones=in_zones,
        aliasing=[a.message for a in _aliases(sig, v, sample_interval, t_b - t_a)],
        statistics=statistics(data, evaluated, cutoff),
        contact_loss_ratio=contact_loss_ratio(data, evaluated),
        bands=band_statistics(data, bands, evaluated),
        psd=contact_force_psd(data, evaluated),
        uplift=uplift(data, evaluated),
        holders=holder_forces(data, evaluated),
        checks=en50367_checks(
            data,
            evaluated,
            lowpass_hz=cutoff,
            target=target,
            mean_tolerance=mean_tolerance,
            contact_loss_limit_percent=contact_loss_limit_percent,
        ),
        warnings=data.warnings,
    )
