"""Contact-force metrics: the paper's cost function, the contact-loss ratio and statistics.

Every function takes either a :class:`~pantors.result.CaseResult` or plain arrays, so it
can be checked on synthetic signals:

* a tuple ``(time, force)``, ``(time, force, speed_kmh)`` or
  ``(time, force, speed_kmh, position)``;
* a mapping with keys ``time``, ``contact_force`` (or ``force``) and optionally
  ``speed_kmh``, ``contact_position`` (or ``position``), ``support_displacement`` and
  ``support_positions``.

For plain arrays without positions, the position is the distance travelled since the
first sample, ``speed_kmh / 3.6 * (time - time[0])``.

**Section.** ``section = (x_from, x_to)`` restricts a metric to the part of the run in
which the contact point is between ``x_from`` and ``x_to`` (metres along the line); it is
clipped to the recorded run. ``section="whole"`` is the whole recorded run. The default,
``None``, is the run's default section (:func:`pantors.sections.default_section`): the two
central spans of a line with more than 2 spans (EN 50318 practice), the whole run for the
paper's 2-span line and for plain arrays. The run-in and run-out zones of a run are
:func:`pantors.sections.end_zones`.

**Cost function.** :func:`cost_function` is eq. (2) of the paper exactly: |f - f_N| sampled
every 0.02 s, trapezoidal area over distance. Its value depends on where the samples fall
(at 300 km/h a sample interval is 1.667 m, a third of the paper's 5 m holder pitch: the
samples see the same three positions relative to the holders all run long), so it warns
with :class:`~pantors.errors.AliasingWarning` when the sampling strobes the holders
(:func:`sampling_aliases`). :func:`cost_function_full` is the same area on every output
sample (the robust figure), :func:`cost_function_phase_spread` eq. (2) at every phase of
its sampling grid (min, mean, max).

**Spectra and bands.** :func:`contact_force_psd` (Welch), :func:`band_statistics`
(0-5 Hz and 5-20 Hz by default). **Line.** :func:`uplift` at every support and holder,
:func:`holder_forces` (extremes and slack counts of the holders or droppers).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .config import _value_text
from .errors import AliasingWarning, ConfigError
from .result import CaseResult
from .sections import resolve_section

__all__ = [
    "Aliasing",
    "BandStatistics",
    "ForcePSD",
    "ForceStatistics",
    "HolderForces",
    "PhaseSpread",
    "Uplift",
    "band_statistics",
    "contact_force_psd",
    "contact_loss_ratio",
    "cost_function",
    "cost_function_full",
    "cost_function_phase_spread",
    "holder_forces",
    "lowpass",
    "sampling_aliases",
    "statistics",
    "summary",
    "uplift",
]

FloatArray = NDArray[np.float64]
Section = tuple[float, float] | Sequence[float] | str | None
SignalLike = CaseResult | Mapping[str, Any] | Sequence[Any]


@dataclass(frozen=True)
class _Signal:
    time: FloatArray
    force: FloatArray
    speed_kmh: float | None
    position: FloatArray | None
    support_displacement: FloatArray | None = None
    support_positions: FloatArray | None = None
    holder_displacement: FloatArray | None = None
    holder_positions: FloatArray | None = None
    holder_force: FloatArray | None = None


def _array(value: ArrayLike, name: str) -> FloatArray:
    array = np.asarray(value, dtype=np.float64)
    if array.ndim != 1:
        raise ConfigError(
            f"data.{name} must be a 1-D array, got shape {array.shape}",
            f"data.{name}",
            f"an array of shape {array.shape}",
            "a 1-D array",
        )
    return array


def _signal(data: SignalLike) -> _Signal:
    if isinstance(data, CaseResult):
        ch = data.channels
        return _Signal(
            ch["time"],
            ch["contact_force"],
            data.speed_kmh,
            ch.get("contact_position"),
            ch.get("support_displacement"),
            data.support_positions if "support_positions" in data.metadata else None,
            ch.get("holder_displacement"),
            data.holder_positions if "holder_positions" in data.metadata else None,
            ch.get("holder_force"),
        )
    if isinstance(data, Mapping):
        force = data.get("contact_force", data.get("force"))
        if "time" not in data or force is None:
            keys = _value_text(sorted(map(str, data)))
            raise ConfigError(
                f"a mapping needs 'time' and 'contact_force' (or 'force') arrays, got keys {keys}",
                "data",
                keys,
                "a mapping with keys 'time' and 'contact_force' (or 'force')",
            )
        position = data.get("contact_position", data.get("position"))
        speed = data.get("speed_kmh")
        supports = data.get("support_displacement")
        support_positions = data.get("support_positions")
        holders = data.get("holder_displacement")
        holder_positions = data.get("holder_positions")
        holder_force = data.get("holder_force")
        sig = _Signal(
            _array(data["time"], "time"),
            _array(force, "contact_force"),
            None if speed is None else float(speed),
            None if position is None else _array(position, "position"),
            None if supports is None else np.atleast_2d(np.asarray(supports, dtype=np.float64)),
            None if support_positions is None else _array(support_positions, "support_positions"),
            None if holders is None else np.atleast_2d(np.asarray(holders, dtype=np.float64)),
            None if holder_positions is None else _array(holder_positions, "holder_positions"),
            None
            if holder_force is None
            else np.atleast_2d(np.asarray(holder_force, dtype=np.float64)),
        )
    elif isinstance(data, Sequence) and 2 <= len(data) <= 4 and not isinstance(data, str):
        time = _array(data[0], "time")
        force = _array(data[1], "force")
        speed = float(data[2]) if len(data) >= 3 and data[2] is not None else None
        position = _array(data[3], "position") if len(data) == 4 else None
        sig = _Signal(time, force, speed, position)
    else:
        raise TypeError(
            "expected a CaseResult, a mapping of arrays or a tuple "
            "(time, force[, speed_kmh[, position]])"
        )
    if sig.time.shape != sig.force.shape:
        raise ConfigError(
            f"time and force must have the same length ({len(sig.time)} != {len(sig.force)})",
            "data.force",
            f"{len(sig.force)} samples",
            f"{len(sig.time)} samples, the length of data.time",
        )
    if sig.position is not None and sig.position.shape != sig.time.shape:
        raise ConfigError(
            f"position must have the length of time ({len(sig.position)} != {len(sig.time)})",
            "data.position",
            f"{len(sig.position)} samples",
            f"{len(sig.time)} samples, the length of data.time",
        )
    if len(sig.time) < 2 or np.any(np.diff(sig.time) <= 0):
        text = _value_text(sig.time)
        raise ConfigError(
            f"time must have at least 2 strictly increasing samples, got {text}",
            "data.time",
            text,
            "at least 2 strictly increasing samples, s",
        )
    return sig


def _positions(sig: _Signal) -> FloatArray:
    if sig.position is not None:
        return sig.position
    if sig.speed_kmh is None:
        raise ConfigError(
            "a section in metres needs positions or a speed: pass (time, force, speed_kmh)",
            "data.speed_kmh",
            "None",
            "a speed in km/h, or the contact positions",
        )
    return sig.speed_kmh / 3.6 * (sig.time - sig.time[0])


def _prepare(data: SignalLike, section: Section) -> tuple[_Signal, tuple[float, float] | None]:
    """The signal and the section resolved to ``(x_from, x_to)`` or None (whole run)."""
    sig = _signal(data)
    return sig, resolve_section(data, section)


def _window(sig: _Signal, section: tuple[float, float] | None) -> tuple[float, float]:
    """Time interval [t_a, t_b] in which the contact point is within the section."""
    if section is None:
        return float(sig.time[0]), float(sig.time[-1])
    x_from, x_to = section
    if not (math.isfinite(x_from) and math.isfinite(x_to)) or x_to <= x_from:
        raise ConfigError(
            f"section must satisfy x_from < x_to, got {section!r}",
            "section",
            _value_text(section),
            "a pair (x_from, x_to) of finite positions in metres with x_from < x_to",
        )
    x = _positions(sig)
    if np.any(np.diff(x) < 0):
        i = int(np.argmax(np.diff(x) < 0))
        raise ConfigError(
            f"the contact position must not decrease along the run: it goes from "
            f"{float(x[i]):g} to {float(x[i + 1]):g} m at sample {i + 1}",
            "data.position",
            _value_text(x),
            "contact positions that do not decrease along the run, m",
        )
    if x[-1] <= x[0]:
        raise ConfigError(
            f"a section in metres needs a moving contact point (speed > 0); the contact "
            f"position stays at {float(x[0]):g} m",
            "data.position",
            f"{float(x[0]):g} to {float(x[-1]):g} m",
            "a contact point that moves along the line (speed > 0)",
        )
    lo, hi = max(x_from, float(x[0])), min(x_to, float(x[-1]))
    if hi <= lo:
        raise ConfigError(
            f"section {section!r} m lies outside the recorded run "
            f"({float(x[0]):g} to {float(x[-1]):g} m)",
            "section",
            _value_text(section),
            f"a section overlapping the recorded run, {float(x[0]):g} to {float(x[-1]):g} m",
        )
    return float(np.interp(lo, x, sig.time)), float(np.interp(hi, x, sig.time))


def _mask(sig: _Signal, window: tuple[float, float]) -> NDArray[np.bool_]:
    t_a, t_b = window
    eps = 1e-9 * max(1.0, abs(t_b))
    return (sig.time >= t_a - eps) & (sig.time <= t_b + eps)


def _check_interval(sample_interval: float) -> None:
    if not (sample_interval > 0 and math.isfinite(sample_interval)):
        raise ConfigError(
            f"sample_interval must be a finite number > 0, got {sample_interval!r}",
            "sample_interval",
            _value_text(sample_interval),
            "a finite number > 0, s",
        )


def _speed(sig: _Signal, what: str) -> float:
    if sig.speed_kmh is None:
        raise ConfigError(
            f"{what} needs the speed: pass (time, force, speed_kmh)",
            "data.speed_kmh",
            "None",
            "a speed in km/h",
        )
    return sig.speed_kmh / 3.6


def _eq2(
    sig: _Signal, v: float, t_first: float, t_b: float, sample_interval: float, f_nominal: float
) -> float:
    """Eq. (2) with samples at t_first + k dt up to the last one <= t_b."""
    n_intervals = math.floor((t_b - t_first) / sample_interval + 1e-9)
    if n_intervals < 1:
        raise ConfigError(
            f"the evaluated section lasts {t_b - t_first:g} s, shorter than one sample "
            f"interval ({sample_interval:g} s)",
            "section",
            f"a section of {t_b - t_first:g} s",
            f"a section lasting at least one sample interval ({sample_interval:g} s)",
        )
    t = t_first + sample_interval * np.arange(n_intervals + 1)
    deviation = np.abs(np.interp(t, sig.time, sig.force) - f_nominal)
    return float(v * sample_interval / 2.0 * np.sum(deviation[:-1] + deviation[1:]))


def cost_function(
    data: SignalLike,
    f_nominal: float = 54.0,
    sample_interval: float = 0.02,
    section: Section = None,
    *,
    warn: bool = True,
) -> float:
    """The paper's cost function CF, eq. (2), in N m.

    CF = sum_i (v / 3.6) (dt / 2) (|f_i - f_N| + |f_{i+1} - f_N|), that is the trapezoidal
    area of the absolute deviation of the contact force from the nominal force, over
    distance travelled.

    * ``f_i`` are samples of the contact force every ``sample_interval`` seconds (the
      paper's dt = 0.02 s), taken by linear interpolation of the recorded force, starting
      at the beginning of the evaluated section. Samples stop at the last one inside the
      section: a remainder shorter than ``sample_interval`` at the end is not counted.
    * ``v`` is the train speed in km/h (so v / 3.6 is in m/s); a stationary run gives 0.
    * The section is the run's default section (see the module docstring).

    The value depends on where the samples fall relative to the holders; see
    :func:`cost_function_phase_spread` for its spread over the phases of the sampling grid
    and :func:`cost_function_full` for the area on every output sample.

    Args:
        data: a CaseResult, or arrays ``(time, force, speed_kmh[, position])``.
        f_nominal: the nominal contact force f_1N, N (54 N in the paper).
        sample_interval: dt of eq. (2), s.
        section: ``(x_from, x_to)`` in metres, ``"whole"``, or None (default section).
        warn: emit :class:`~pantors.errors.AliasingWarning` when the sampling strobes
            the holders or spans (:func:`sampling_aliases`).

    Returns:
        CF in N m.

    Warns:
        AliasingWarning: the sample spacing v dt is (nearly) a simple fraction of the
            holder or span pitch, so the samples see only a few positions relative to them.
    """
    _check_interval(sample_interval)
    sig, resolved = _prepare(data, section)
    v = _speed(sig, "cost_function")
    t_a, t_b = _window(sig, resolved)
    value = _eq2(sig, v, t_a, t_b, sample_interval, f_nominal)
    if warn:
        for alias in _aliases(sig, v, sample_interval, t_b - t_a):
            warnings.warn(alias.message, AliasingWarning, stacklevel=2)
    return value


def cost_function_full(data: SignalLike, f_nominal: float = 54.0, section: Section = None) -> float:
    """CF on the full output grid, N m: the area of |f - f_N| over distance.

    Eq. (2)'s area on every recorded sample (1 ms in the presets: 0.11 m at 400 km/h, 45
    samples per 5 m holder pitch) instead of one sample every 0.02 s, from the start to the
    end of the section (the force at the section's ends by linear interpolation). The
    force is taken as linear between samples and |f - f_N| is integrated exactly: the
    trapezoidal rule of eq. (2) in every interval, except that an interval in which the
    force crosses f_N is split at the crossing (area h (d0^2 + d1^2) / (2 (|d0| + |d1|))
    with d0, d1 the deviations at its ends, instead of h (|d0| + |d1|) / 2). That keeps
    the value from moving with where the samples fall around the crossings. It does not
    depend on a sampling phase, and it counts the whole section, so it is the figure to
    compare runs by.

    Args:
        data: a CaseResult, or arrays ``(time, force, speed_kmh[, position])``.
        f_nominal: the nominal contact force, N.
        section: ``(x_from, x_to)`` in metres, ``"whole"``, or None (default section).
    """
    sig, resolved = _prepare(data, section)
    v = _speed(sig, "cost_function_full")
    t_a, t_b = _window(sig, resolved)
    inner = sig.time[(sig.time > t_a) & (sig.time < t_b)]
    t = np.concatenate(([t_a], inner, [t_b]))
    d = np.interp(t, sig.time, sig.force) - f_nominal
    d0, d1 = d[:-1], d[1:]
    h = np.diff(t)
    a0, a1 = np.abs(d0), np.abs(d1)
    crossing = d0 * d1 < 0
    total = a0 + a1
    safe = np.where(crossing, total, 1.0)
    area = np.where(crossing, (d0 * d0 + d1 * d1) / (2.0 * safe), 0.5 * total) * h
    return float(v * np.sum(area))


def _cost_function_full_in_zones(
    data: SignalLike,
    f_nominal: float,
    zones: Any,
    section: tuple[float, float] | None,
) -> float | None:
    """:func:`cost_function_full` over the end zones (:func:`pantors.sections.end_zones`)
    clipped to the evaluated ``section`` (None: the whole run), N m; None without zones.

    The one place this sum is made: :func:`pantors.report` and the study engine use it.
    """
    if zones is None:
        return None
    in_zones = 0.0
    for zone in (zones.run_in, zones.run_out):
        if zone is None:
            continue
        lo = zone[0] if section is None else max(zone[0], section[0])
        hi = zone[1] if section is None else min(zone[1], section[1])
        if hi > lo:
            in_zones += cost_function_full(data, f_nominal, (lo, hi))
    return in_zones


@dataclass(frozen=True)
class PhaseSpread:
    """Eq. (2) at every phase of its sampling grid (see :func:`cost_function_phase_spread`).

    Attributes:
        minimum, mean, maximum: of the CF values over the phases, N m.
        phases: start offsets of the sampling grid after the start of the section, s.
        values: CF at each phase, N m (``values[0]`` is :func:`cost_function`).
        sample_interval: dt of eq. (2), s.
    """

    minimum: float
    mean: float
    maximum: float
    phases: tuple[float, ...]
    values: tuple[float, ...]
    sample_interval: float

    @property
    def spread(self) -> float:
        """max - min, N m."""
        return self.maximum - self.minimum

    @property
    def relative_spread(self) -> float:
        """(max - min) / mean (0 for a zero mean)."""
        return self.spread / self.mean if self.mean else 0.0

    def as_dict(self) -> dict[str, Any]:
        """The spread as a plain dictionary (lists for the tuples)."""
        out = asdict(self)
        out["phases"], out["values"] = list(self.phases), list(self.values)
        out["relative_spread"] = self.relative_spread
        return out


def _grid_step(sig: _Signal) -> float:
    return float(np.median(np.diff(sig.time)))


def cost_function_phase_spread(
    data: SignalLike,
    f_nominal: float = 54.0,
    sample_interval: float = 0.02,
    section: Section = None,
    n_phases: int | None = None,
) -> PhaseSpread:
    """The spread of eq. (2) over every phase of its sampling grid.

    Eq. (2) samples the force every ``sample_interval`` from the start of the section. Here
    the start of the sampling grid moves by ``phi = k * sample_interval / n_phases``,
    k = 0 .. n_phases - 1, inside the same section (each grid keeps eq. (2)'s rule: the
    remainders before its first and after its last sample are not counted). The default
    ``n_phases`` is the number of output samples per sample interval (20 for 0.02 s on
    the presets' 1 ms output grid: phases 0, 1, ..., 19 ms).

    Returns:
        The minimum, mean and maximum CF over the phases, N m, with every value.
    """
    _check_interval(sample_interval)
    sig, resolved = _prepare(data, section)
    v = _speed(sig, "cost_function_phase_spread")
    t_a, t_b = _window(sig, resolved)
    if n_phases is None:
        n_phases = max(1, round(sample_interval / _grid_step(sig)))
    if int(n_phases) < 1:
        raise ConfigError(
            f"n_phases must be >= 1, got {n_phases!r}",
            "n_phases",
            _value_text(n_phases),
            "an integer >= 1, or None",
        )
    phases = tuple(sample_interval * k / int(n_phases) for k in range(int(n_phases)))
    values = tuple(_eq2(sig, v, t_a + p, t_b, sample_interval, f_nominal) for p in phases)
    return PhaseSpread(
        minimum=min(values),
        mean=float(np.mean(values)),
        maximum=max(values),
        phases=phases,
        values=values,
        sample_interval=sample_interval,
    )


@dataclass(frozen=True)
class Aliasing:
    """A sampling interval that strobes a periodic feature of the line.

    Attributes:
        feature: ``"holder"`` (holder or dropper pitch) or ``"span"``.
        pitch: the period of the feature along the line, m.
        sample_spacing: distance between two samples, v * dt, m.
        harmonic: q, the harmonic of the passing frequency v / pitch that aliases.
        multiple: m, the harmonic of the sampling frequency it meets (q * spacing ~ m * pitch).
        beats: cycles of the aliased frequency |q v / pitch - m / dt| within the evaluated
            run; below ``min_beats`` the samples strobe.
        message: the warning text.
    """

    feature: str
    pitch: float
    sample_spacing: float
    harmonic: int
    multiple: int
    beats: float
    message: str


def _pitches(sig: _Signal) -> list[tuple[str, float]]:
    out: list[tuple[str, float]] = []
    if sig.holder_positions is not None and len(sig.holder_positions) >= 2:
        gaps = np.diff(np.sort(sig.holder_positions))
        if gaps[0] > 0 and np.all(np.abs(gaps - gaps[0]) <= 1e-6 * gaps[0]):
            out.append(("holder", float(gaps[0])))
    if sig.support_positions is not None and len(sig.support_positions) >= 2:
        gaps = np.diff(np.sort(sig.support_positions))
        if gaps[0] > 0 and np.all(np.abs(gaps - gaps[0]) <= 1e-6 * gaps[0]):
            out.append(("span", float(gaps[0])))
    return out


def _aliases(
    sig: _Signal,
    v: float,
    sample_interval: float,
    duration: float,
    max_harmonic: int = 6,
    min_beats: float = 1.0,
    pitches: Sequence[tuple[str, float]] | None = None,
) -> list[Aliasing]:
    spacing = v * sample_interval
    if not spacing > 0:
        return []
    n_intervals = duration / sample_interval
    found: list[Aliasing] = []
    for feature, pitch in pitches if pitches is not None else _pitches(sig):
        ratio = spacing / pitch
        for q in range(1, int(max_harmonic) + 1):
            m = round(q * ratio)
            if m < 1:
                continue
            beats = n_intervals * abs(q * ratio - m)
            if beats < min_beats:
                found.append(
                    Aliasing(
                        feature=feature,
                        pitch=pitch,
                        sample_spacing=spacing,
                        harmonic=q,
                        multiple=m,
                        beats=beats,
                        message=(
                            f"the CF sampling aliases the {feature} pitch: samples every "
                            f"{sample_interval:g} s are {spacing:.4g} m apart at "
                            f"{3.6 * v:g} km/h, {m}/{q} of the {pitch:g} m {feature} pitch, so "
                            f"they see only {q} position(s) relative to the {feature}s "
                            f"({beats:.2g} beat cycles in the run); eq. (2) then depends on "
                            "the sampling phase: use cost_function_full() or "
                            "cost_function_phase_spread()"
                        ),
                    )
                )
                break
        else:
            if ratio > 0.5:
                found.append(
                    Aliasing(
                        feature=feature,
                        pitch=pitch,
                        sample_spacing=spacing,
                        harmonic=1,
                        multiple=round(ratio),
                        beats=n_intervals * abs(ratio - round(ratio)),
                        message=(
                            f"the CF sampling undersamples the {feature} pitch: samples "
                            f"{spacing:.4g} m apart at {3.6 * v:g} km/h, more than half the "
                            f"{pitch:g} m {feature} pitch (the passing frequency is above "
                            "the Nyquist frequency of the sampling)"
                        ),
                    )
                )
    return found


def sampling_aliases(
    data: SignalLike,
    sample_interval: float = 0.02,
    section: Section = None,
    *,
    max_harmonic: int = 6,
    min_beats: float = 1.0,
    pitches: Sequence[float] | None = None,
) -> list[Aliasing]:
    """Whether sampling every ``sample_interval`` strobes the holders or the spans.

    **Criterion.** The contact point passes holders of pitch p at f_p = v / p; the samples
    come at f_s = 1 / dt, d = v dt apart. The q-th harmonic of f_p appears in the samples
    at the alias frequency |q f_p - m f_s| = f_s |q d / p - m| (m the nearest integer).
    When that alias completes fewer than ``min_beats`` (1) cycles within the evaluated
    run, i.e. N |q d / p - m| < min_beats with N the number of sample intervals, the
    samples strobe: all run long they fall on (nearly) the same q positions relative to
    the holders, and that harmonic enters eq. (2) as a bias that depends on the sampling
    phase. It is checked for q = 1 .. ``max_harmonic`` (6) against the holder pitch (when
    the holders are evenly spaced; the droppers of a catenary are not, and their pattern
    repeats with the span) and the span length. A spacing over half a pitch
    (the passing frequency above the Nyquist frequency f_s / 2) is reported too.

    Example: the paper's line at 300 km/h: d = 83.33 m/s * 0.02 s = 1.667 m = 1/3 of the
    5 m holder pitch (q = 3, m = 1, N |3 d / p - 1| = 0): it strobes three positions. At
    250 km/h d = 1.389 m = 0.278 p; the nearest fractions with q <= 6, 1/4 and 2/7 aside,
    leave 8 beat cycles in the 1.44 s run: no aliasing.

    Args:
        data: a CaseResult (its holder and support positions), or arrays with ``speed_kmh``
            and ``pitches``.
        sample_interval: dt of eq. (2), s.
        section: the evaluated section (its duration sets N).
        max_harmonic: highest harmonic q checked.
        min_beats: beat cycles below which the sampling counts as strobing.
        pitches: pitches to check, m (default: those of the line in ``data``).

    Returns:
        One :class:`Aliasing` per aliased feature (empty: none).
    """
    _check_interval(sample_interval)
    sig, resolved = _prepare(data, section)
    v = _speed(sig, "sampling_aliases")
    t_a, t_b = _window(sig, resolved)
    given = None if pitches is None else [("pitch", float(p)) for p in pitches]
    return _aliases(sig, v, sample_interval, t_b - t_a, max_harmonic, min_beats, given)


def contact_loss_ratio(data: SignalLike, section: Section = None, threshold: float = 0.0) -> float:
    """Fraction (0 to 1, not percent) of the evaluated time with zero contact force.

    Returns a **fraction**: 0.0123 means 1.23 % of the time. Multiply by 100 for the
    percentage of the paper's Fig. 10 (:func:`summary` and :func:`pantors.report` give
    both, ``contact_loss_ratio`` and ``contact_loss_percent``).

    Time-weighted on the output grid: each sample stands for half of each interval next
    to it (trapezoidal weights), and it counts as lost contact when its force is
    ``<= threshold`` (the core clamps the force to 0 N when the strip leaves the wire).
    Only the samples inside the section count (default: the run's default section).
    """
    sig, resolved = _prepare(data, section)
    mask = _mask(sig, _window(sig, resolved))
    t = sig.time[mask]
    lost = (sig.force[mask] <= threshold).astype(np.float64)
    if len(t) == 1:
        return float(lost[0])
    dt = np.diff(t)
    weights = np.zeros_like(t)
    weights[:-1] += dt / 2.0
    weights[1:] += dt / 2.0
    return float(np.sum(weights * lost) / np.sum(weights))


@dataclass(frozen=True)
class ForceStatistics:
    """Statistics of the (low-pass filtered) contact force over a section, N.

    ``max_support_uplift`` is the largest vertical displacement (m, up positive) of the
    wire at the supports inside the section over the evaluated time, or None when the
    data has no support displacements (plain arrays) or no support is in the section.
    ``lowpass_hz`` is None when the force was not filtered.
    """

    mean: float
    std: float
    max: float
    min: float
    mean_plus_3sigma: float
    mean_minus_3sigma: float
    max_support_uplift: float | None
    lowpass_hz: float | None
    t_from: float
    t_to: float
    n_samples: int

    def as_dict(self) -> dict[str, Any]:
        """The statistics as a plain dictionary."""
        return asdict(self)


def _no_filter(cutoff: float | None) -> bool:
    """None or 0 mean "no filter" (as the CLI's ``--lowpass 0``); negative is an error."""
    if cutoff is None:
        return True
    if not math.isfinite(cutoff) or cutoff < 0:
        raise ConfigError(
            f"lowpass_hz = {cutoff!r} must be a finite number > 0, or 0 or None for no filter",
            "lowpass_hz",
            _value_text(cutoff),
            "a finite number > 0 (Hz), or 0 or None for no filter",
        )
    return cutoff == 0


def _uniform(time: FloatArray, values: FloatArray) -> tuple[FloatArray, FloatArray, float, bool]:
    """The signal on a uniform grid (resampled with the median step when it is not)."""
    steps = np.diff(time)
    dt = float(np.median(steps))
    uniform = bool(np.max(np.abs(steps - dt)) <= 1e-6 * dt)
    if uniform:
        return time, values, dt, True
    n = max(round((time[-1] - time[0]) / dt), 1) + 1
    grid = np.linspace(time[0], time[-1], n)
    return grid, np.interp(grid, time, values), float(grid[1] - grid[0]), False


def lowpass(time: ArrayLike, force: ArrayLike, lowpass_hz: float | None) -> FloatArray:
    """Zero-phase low-pass filter of a sampled signal.

    A 4th-order Butterworth filter applied forward and backward
    (``scipy.signal.filtfilt``): no phase shift, gain 1/2 at ``lowpass_hz``. ``None`` or
    ``0`` return the signal unchanged (no filter, as ``--lowpass 0`` on the command line).

    A grid that is not uniform (the core's last sample falls at the end of the run, off the
    output grid) is resampled linearly onto a uniform grid with the median step, filtered
    there and interpolated back onto the original times.
    """
    time = np.asarray(time, dtype=np.float64)
    force = np.asarray(force, dtype=np.float64)
    if _no_filter(lowpass_hz):
        return force
    assert lowpass_hz is not None
    from scipy import signal

    if len(time) < 2:
        raise ConfigError(
            f"low-pass filtering needs at least 2 samples in time, got {len(time)}",
            "time",
            f"an array of {len(time)} sample(s)",
            "at least 2 samples",
        )
    grid, values, dt, uniform = _uniform(time, force)
    nyquist = 0.5 / dt
    if not (0 < lowpass_hz < nyquist):
        raise ConfigError(
            f"lowpass_hz = {lowpass_hz!r} must be in (0, {nyquist:g}) Hz, below the Nyquist "
            f"frequency of the {dt:g} s output grid; use None or 0 for no filter",
            "lowpass_hz",
            _value_text(lowpass_hz),
            f"a number in (0, {nyquist:g}) Hz, or 0 or None for no filter",
        )
    b, a = signal.butter(4, lowpass_hz, btype="low", fs=1.0 / dt)
    padlen = min(3 * max(len(a), len(b)), len(values) - 1)
    filtered = signal.filtfilt(b, a, values, padlen=padlen)
    return filtered if uniform else np.interp(time, grid, filtered)


def _max_at(
    displacement: FloatArray | None,
    positions: FloatArray | None,
    mask: NDArray[np.bool_],
    section: tuple[float, float] | None,
) -> tuple[FloatArray, FloatArray]:
    """Positions inside the section and the largest displacement at each over the mask."""
    if displacement is None or not displacement.size or positions is None:
        return np.empty(0), np.empty(0)
    if displacement.shape[1] != len(positions):
        return np.empty(0), np.empty(0)
    columns = np.ones(len(positions), dtype=bool)
    if section is not None:
        lo, hi = sorted(section)
        columns = (positions >= lo) & (positions <= hi)
    if not np.any(columns) or not np.any(mask):
        return np.empty(0), np.empty(0)
    return positions[columns], np.max(displacement[mask][:, columns], axis=0)


def statistics(
    data: SignalLike, section: Section = None, lowpass_hz: float | None = 20.0
) -> ForceStatistics:
    """Mean, standard deviation, max, min and mean +/- 3 sigma of the contact force.

    The force is low-pass filtered first, as EN 50317/50318 evaluate it (0-20 Hz): a
    zero-phase 4th-order Butterworth filter (``scipy.signal.butter`` order 4 applied
    forward and backward with ``scipy.signal.filtfilt``, so the effective order is 8 and
    the gain at ``lowpass_hz`` is 1/2), on the whole record before the section is cut out
    (which keeps the filter's edge effects out of an inner section). ``lowpass_hz=None``
    or ``0`` skips the filter (``lowpass_hz`` is then None in the result). The standard
    deviation is the population one (ddof = 0).

    Also returns the maximum uplift at the supports inside the section (from the
    ``support_displacement`` channel: the wire's vertical displacement at each support
    as the core records it).

    Args:
        data: a CaseResult, or arrays ``(time, force[, speed_kmh[, position]])``.
        section: ``(x_from, x_to)`` in metres, ``"whole"``, or None (default section).
        lowpass_hz: cut-off of the low-pass filter, Hz, or None / 0 for none.
    """
    sig, resolved = _prepare(data, section)
    cutoff = None if _no_filter(lowpass_hz) else lowpass_hz
    window = _window(sig, resolved)
    filtered = lowpass(sig.time, sig.force, cutoff)
    mask = _mask(sig, window)
    values = filtered[mask]
    mean = float(np.mean(values))
    std = float(np.std(values))
    uplift: float | None = None
    if sig.support_displacement is not None and sig.support_displacement.size:
        columns = np.ones(sig.support_displacement.shape[1], dtype=bool)
        if resolved is not None and sig.support_positions is not None:
            lo, hi = sorted(resolved)
            columns = (sig.support_positions >= lo) & (sig.support_positions <= hi)
        if np.any(columns):
            uplift = float(np.max(sig.support_displacement[mask][:, columns]))
    return ForceStatistics(
        mean=mean,
        std=std,
        max=float(np.max(values)),
        min=float(np.min(values)),
        mean_plus_3sigma=mean + 3.0 * std,
        mean_minus_3sigma=mean - 3.0 * std,
        max_support_uplift=uplift,
        lowpass_hz=cutoff,
        t_from=window[0],
        t_to=window[1],
        n_samples=int(np.count_nonzero(mask)),
    )


@dataclass(frozen=True)
class BandStatistics:
    """Statistics of the contact force filtered to one frequency band, N.

    ``low_hz = 0`` is a low-pass band (its mean is the mean force); otherwise a band-pass
    band (mean close to 0). ``rms_about_mean`` equals ``std``.
    """

    low_hz: float
    high_hz: float
    mean: float
    std: float
    max: float
    min: float
    n_samples: int

    def as_dict(self) -> dict[str, Any]:
        """The statistics as a plain dictionary."""
        return asdict(self)


def _band_filter(time: FloatArray, force: FloatArray, low: float, high: float) -> FloatArray:
    from scipy import signal

    grid, values, dt, uniform = _uniform(time, force)
    nyquist = 0.5 / dt
    if not (0 <= low < high < nyquist):
        raise ConfigError(
            f"bands: band ({low:g}, {high:g}) Hz must satisfy 0 <= low < high < {nyquist:g} Hz "
            f"(the Nyquist frequency of the {dt:g} s output grid)",
            "bands",
            f"({low:g}, {high:g})",
            f"bands (low, high) with 0 <= low < high < {nyquist:g} Hz",
        )
    if low == 0:
        sos = signal.butter(4, high, btype="low", fs=1.0 / dt, output="sos")
    else:
        sos = signal.butter(4, (low, high), btype="band", fs=1.0 / dt, output="sos")
    padlen = min(3 * (2 * len(sos) + 1), len(values) - 1)
    filtered = signal.sosfiltfilt(sos, values, padlen=padlen)
    return filtered if uniform else np.interp(time, grid, filtered)


def band_statistics(
    data: SignalLike,
    bands: Sequence[tuple[float, float]] = ((0.0, 5.0), (5.0, 20.0)),
    section: Section = None,
) -> list[BandStatistics]:
    """Statistics of the contact force in frequency bands (default 0-5 Hz and 5-20 Hz).

    Each band is a zero-phase 4th-order Butterworth filter applied forward and backward
    (``scipy.signal.sosfiltfilt``): a low-pass filter for a band from 0 Hz, a band-pass
    filter otherwise (gain 1/2 at the band edges, 1 inside). The whole record is filtered
    before the section is cut out, as in :func:`statistics`. The 0-5 Hz band holds the
    pantograph's frame and body motion and the span passing (1.7 Hz at 300 km/h on 50 m
    spans); the 5-20 Hz band the head and strip response and the holder passing.

    Args:
        data: a CaseResult, or arrays ``(time, force[, speed_kmh[, position]])``.
        bands: ``(low_hz, high_hz)`` pairs.
        section: ``(x_from, x_to)`` in metres, ``"whole"``, or None (default section).
    """
    sig, resolved = _prepare(data, section)
    mask = _mask(sig, _window(sig, resolved))
    out = []
    for low, high in bands:
        values = _band_filter(sig.time, sig.force, float(low), float(high))[mask]
        out.append(
            BandStatistics(
                low_hz=float(low),
                high_hz=float(high),
                mean=float(np.mean(values)),
                std=float(np.std(values)),
                max=float(np.max(values)),
                min=float(np.min(values)),
                n_samples=int(values.size),
            )
        )
    return out


@dataclass(frozen=True, eq=False)
class ForcePSD:
    """One-sided power spectral density of the contact force (Welch), N^2/Hz.

    Attributes:
        frequency: Hz.
        psd: N^2/Hz, one-sided: its integral over 0 .. fs/2 is the variance.
        fs: sampling frequency of the output grid, Hz.
        nperseg: samples per Welch segment (resolution fs / nperseg).
        t_from, t_to: the evaluated time, s.
    """

    frequency: FloatArray
    psd: FloatArray
    fs: float
    nperseg: int
    t_from: float
    t_to: float

    def band_power(self, low_hz: float, high_hz: float) -> float:
        """Power of the PSD in ``low_hz <= f < high_hz``, N^2.

        The sum of the bins whose frequency lies in the band times the bin width
        fs / nperseg (the rectangle rule of Welch's estimate; over all bins it is the
        variance of the detrended force).
        """
        keep = (self.frequency >= low_hz) & (self.frequency < high_hz)
        return float(np.sum(self.psd[keep]) * self.fs / self.nperseg)

    def band_rms(self, low_hz: float, high_hz: float) -> float:
        """RMS of the force in the band, sqrt(band_power), N."""
        return math.sqrt(max(self.band_power(low_hz, high_hz), 0.0))


def contact_force_psd(
    data: SignalLike,
    section: Section = None,
    *,
    nperseg: int | None = None,
    window: str = "hann",
    detrend: str | Callable[..., Any] = "constant",
) -> ForcePSD:
    """Welch estimate of the contact force PSD over the section (``scipy.signal.welch``).

    The force in the section, on its uniform output grid, is split into segments of
    ``nperseg`` samples overlapping by half; each is detrended (mean removed), tapered
    with a Hann window and transformed; the periodograms are averaged. One-sided density
    scaling: the integral of the PSD over frequency is the variance of the force (the
    mean is removed). Default ``nperseg``: half the section (3 averaged segments; a
    resolution of 1/(half the section's duration): 1.7 Hz on the 1.2 s run at 300 km/h),
    at least 16 samples.
    """
    from scipy import signal

    sig, resolved = _prepare(data, section)
    window_t = _window(sig, resolved)
    mask = _mask(sig, window_t)
    t, f = sig.time[mask], sig.force[mask]
    if len(t) < 16:
        raise ConfigError(
            f"the PSD needs at least 16 samples in the section, got {len(t)}",
            "section",
            "the whole run" if resolved is None else _value_text(resolved),
            "a section holding at least 16 output samples",
        )
    _, values, dt, _ = _uniform(t, f)
    n = len(values)
    seg = int(nperseg) if nperseg is not None else max(16, n // 2)
    if not 2 <= seg <= n:
        raise ConfigError(
            f"nperseg must be in [2, {n}] (samples in the section), got {seg}",
            "nperseg",
            _value_text(nperseg),
            f"an integer in [2, {n}] (samples in the section), or None",
        )
    freq, psd = signal.welch(
        values,
        fs=1.0 / dt,
        window=window,
        nperseg=seg,
        noverlap=seg // 2,
        detrend=detrend,  # type: ignore[arg-type]
        scaling="density",
    )
    return ForcePSD(
        frequency=np.asarray(freq, dtype=np.float64),
        psd=np.asarray(psd, dtype=np.float64),
        fs=1.0 / dt,
        nperseg=seg,
        t_from=window_t[0],
        t_to=window_t[1],
    )


@dataclass(frozen=True, eq=False)
class Uplift:
    """Largest upward displacement of the wire at each support and holder, m.

    Over the evaluated time, at the points inside the section. For a catenary the
    supports are the steady arms (the contact wire at each support) and the holders its
    droppers. Displacements are measured from the static state, up positive.
    """

    support_positions: FloatArray
    support_max: FloatArray
    holder_positions: FloatArray
    holder_max: FloatArray

    @property
    def max_support(self) -> float | None:
        """The largest uplift at a support, m (None: no support in the section)."""
        return float(np.max(self.support_max)) if self.support_max.size else None

    @property
    def max_holder(self) -> float | None:
        """The largest uplift at a holder or dropper, m (None: none in the section)."""
        return float(np.max(self.holder_max)) if self.holder_max.size else None


def uplift(data: SignalLike, section: Section = None) -> Uplift:
    """Uplift at every support and holder (steady arm and dropper of a catenary).

    From the ``support_displacement`` and ``holder_displacement`` channels, over the time
    the contact point is in the section, at the supports and holders inside it.
    """
    sig, resolved = _prepare(data, section)
    mask = _mask(sig, _window(sig, resolved))
    sp, smax = _max_at(sig.support_displacement, sig.support_positions, mask, resolved)
    hp, hmax = _max_at(sig.holder_displacement, sig.holder_positions, mask, resolved)
    return Uplift(sp, smax, hp, hmax)


@dataclass(frozen=True, eq=False)
class HolderForces:
    """Force extremes and slack counts of the holders (trolley) or droppers (catenary).

    Over the evaluated time, at the holders inside the section; tension positive, N.

    Attributes:
        positions: holder positions, m.
        static: force at the start of the run (the static state), N.
        max, min: extremes over the evaluated time, N.
        slack_samples: output samples with force <= ``threshold`` (slack: a slack dropper
            carries 0 N; a holder that carries compression, ``wire.holder_slack = false``,
            counts when it is in compression, i.e. when a real dropper would be slack).
        slack_events: separate slack episodes (entries into slack) per holder.
        slack_fraction: share of the evaluated time slack (0 to 1) per holder.
        threshold: the slack threshold, N.
    """

    positions: FloatArray
    static: FloatArray
    max: FloatArray
    min: FloatArray
    slack_samples: NDArray[np.int64]
    slack_events: NDArray[np.int64]
    slack_fraction: FloatArray
    threshold: float

    @property
    def n_slack_holders(self) -> int:
        """Holders that went slack at least once."""
        return int(np.count_nonzero(self.slack_samples))

    @property
    def total_slack_events(self) -> int:
        """Slack episodes of all holders together."""
        return int(np.sum(self.slack_events))


def holder_forces(
    data: SignalLike, section: Section = None, threshold: float = 0.0
) -> HolderForces | None:
    """Holder (dropper) force extremes and slack counts, or None without the channel.

    Needs the ``holder_force`` channel (recorded by the core since this version: tension
    in each holder or dropper, spring + preload + damper, 0 while a slack dropper is
    slack).
    """
    sig, resolved = _prepare(data, section)
    force, positions = sig.holder_force, sig.holder_positions
    if force is None or positions is None or force.size == 0:
        return None
    if force.shape != (len(sig.time), len(positions)):
        expected = f"({len(sig.time)}, {len(positions)})"
        raise ConfigError(
            f"holder_force has shape {force.shape}, expected {expected}",
            "data.holder_force",
            f"an array of shape {force.shape}",
            f"an array of shape {expected} (samples, holders)",
        )
    mask = _mask(sig, _window(sig, resolved))
    columns = np.ones(len(positions), dtype=bool)
    if resolved is not None:
        lo, hi = sorted(resolved)
        columns = (positions >= lo) & (positions <= hi)
    f = force[mask][:, columns]
    slack = f <= threshold
    entries = np.count_nonzero(slack[1:] & ~slack[:-1], axis=0) + slack[0].astype(np.int64)
    return HolderForces(
        positions=positions[columns],
        static=force[0, columns],
        max=np.max(f, axis=0) if f.size else np.empty(0),
        min=np.min(f, axis=0) if f.size else np.empty(0),
        slack_samples=np.count_nonzero(slack, axis=0).astype(np.int64),
        slack_events=entries.astype(np.int64),
        slack_fraction=np.mean(slack, axis=0) if f.size else np.empty(0),
        threshold=float(threshold),
    )


def summary(
    data: SignalLike,
    *,
    f_nominal: float = 54.0,
    sample_interval: float = 0.02,
    section: Section = None,
    lowpass_hz: float | None = 20.0,
) -> dict[str, Any]:
    """CF, the contact-loss ratio and the statistics of one run in one dictionary.

    Keys: ``cf`` (eq. (2), N m), ``cf_full`` (every output sample, N m), ``cf_phase_min``,
    ``cf_phase_mean``, ``cf_phase_max`` (eq. (2) over its sampling phases, N m),
    ``cf_phase_values`` (eq. (2) at each phase, N m),
    ``aliasing`` (the warnings' texts), ``contact_loss_ratio`` (a fraction, 0-1),
    ``contact_loss_percent`` and the fields of :class:`ForceStatistics`, with the settings
    used (``f_nominal``, ``sample_interval``, ``section``: the section evaluated, None for
    the whole run).
    """
    sig, resolved = _prepare(data, section)
    evaluated: Section = "whole" if resolved is None else resolved
    stats = statistics(data, section=evaluated, lowpass_hz=lowpass_hz)
    ratio = contact_loss_ratio(data, section=evaluated)
    spread = cost_function_phase_spread(data, f_nominal, sample_interval, evaluated)
    t_a, t_b = _window(sig, resolved)
    v = _speed(sig, "summary")
    aliases = _aliases(sig, v, sample_interval, t_b - t_a)
    return {
        "cf": cost_function(data, f_nominal, sample_interval, evaluated, warn=False),
        "cf_full": cost_function_full(data, f_nominal, evaluated),
        "cf_phase_min": spread.minimum,
        "cf_phase_mean": spread.mean,
        "cf_phase_max": spread.maximum,
        "cf_phase_values": list(spread.values),
        "aliasing": [a.message for a in aliases],
        "contact_loss_ratio": ratio,
        "contact_loss_percent": 100.0 * ratio,
        **stats.as_dict(),
        "f_nominal": f_nominal,
        "sample_interval": sample_interval,
        "section": None if resolved is None else [float(x) for x in resolved],
    }
