"""Measured frequency responses: data checks, the H1 estimate, coherence weights, CSV.

:func:`h1_estimate` turns excitation and response time series into an FRF with its
coherence; ``_data`` validates what :func:`~pantors.identify.fit_pantograph` is given
and brings it to frequencies, FRF and weights; :func:`read_csv` reads a record.
"""

from __future__ import annotations

import csv
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .errors import DataError, ModelError
from .model import ComplexArray, FloatArray


def _real_vector(value: Any, name: str, min_len: int = 1) -> FloatArray:
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise DataError(f"{name} must be an array of real numbers ({exc})", name) from None
    if arr.ndim != 1:
        raise DataError(f"{name} must be a 1-D array, got shape {arr.shape}", name)
    if arr.size < min_len:
        raise DataError(f"{name} has {arr.size} values, needs at least {min_len}", name)
    bad = np.flatnonzero(~np.isfinite(arr))
    if bad.size:
        raise DataError(
            f"{name} contains {bad.size} non-finite value(s) (NaN or inf), the first at "
            f"index {bad[0]}: {arr[bad[0]]!r}",
            name,
        )
    return arr


def _complex_vector(value: Any, name: str) -> ComplexArray:
    arr = np.asarray(value)
    if not np.iscomplexobj(arr):
        raise DataError(
            f"{name} must be complex (magnitude and phase), got dtype {arr.dtype}; build it "
            "as re + 1j * im",
            name,
        )
    arr = arr.astype(np.complex128)
    if arr.ndim != 1:
        raise DataError(f"{name} must be a 1-D array, got shape {arr.shape}", name)
    bad = np.flatnonzero(~np.isfinite(arr))
    if bad.size:
        raise DataError(
            f"{name} contains {bad.size} non-finite value(s) (NaN or inf), the first at "
            f"index {bad[0]}: {arr[bad[0]]!r}",
            name,
        )
    zero = np.flatnonzero(arr == 0)
    if zero.size:
        raise DataError(
            f"{name} is exactly zero at index {zero[0]}: a relative fit needs a non-zero "
            "response at every frequency (drop that point)",
            name,
        )
    return arr


def _check_frequencies(f: FloatArray, name: str = "frequencies") -> None:
    if np.any(f <= 0):
        i = int(np.flatnonzero(f <= 0)[0])
        raise DataError(f"{name}[{i}] = {f[i]!r}: frequencies must be > 0 Hz", name)
    steps = np.diff(f)
    if np.any(steps <= 0):
        i = int(np.flatnonzero(steps <= 0)[0])
        raise DataError(
            f"{name} must be strictly increasing: {name}[{i}] = {f[i]!r} is followed by "
            f"{name}[{i + 1}] = {f[i + 1]!r}",
            name,
        )


@dataclass(frozen=True)
class FrequencyResponse:
    """A frequency response: ``values`` at ``frequencies`` (Hz), optional coherence.

    ``averages`` is the number of Welch segments of an H1 estimate (None otherwise).
    """

    frequencies: FloatArray
    values: ComplexArray
    coherence: FloatArray | None = None
    averages: int | None = None

    def random_error(self) -> FloatArray | None:
        """Normalised random error of the H1 estimate, ``sqrt(1 - γ²) / (|γ| sqrt(2 n_d))``
        (Bendat & Piersol): the standard deviation of ``|H|`` relative to ``|H|`` and of
        the phase in radians, per frequency."""
        if self.coherence is None or not self.averages:
            return None
        g = np.clip(self.coherence, 1e-6, 0.999)
        return np.sqrt((1.0 - g) / (2.0 * self.averages * g))

    def __len__(self) -> int:
        return int(self.frequencies.size)


def h1_estimate(
    excitation: ArrayLike,
    response: ArrayLike,
    sample_rate: float,
    *,
    nperseg: int | None = None,
    f_range: tuple[float, float] | None = None,
) -> FrequencyResponse:
    """The H1 estimate ``Pxy/Pxx`` of the FRF and the coherence (Welch, Hann, 50 %).

    Only frequencies inside ``f_range`` (default: the band in which the excitation has
    at least 1e-3 of its peak power) are kept, and none below 8 frequency resolutions
    (``8 * sample_rate / nperseg``), where leakage biases the estimate most.

    Args:
        nperseg: samples per Welch segment; default the largest power of two that gives
            at least 8 segments.
    """
    from scipy import signal

    x = _real_vector(excitation, "excitation", 16)
    y = _real_vector(response, "response", 16)
    if x.size != y.size:
        raise DataError(
            f"excitation has {x.size} samples but response has {y.size}: they must be "
            "recorded together",
            "response",
        )
    if not (math.isfinite(sample_rate) and sample_rate > 0):
        raise DataError(f"sample_rate = {sample_rate!r} must be finite and > 0", "sample_rate")
    if nperseg is None:
        nperseg = 2 ** max(4, math.floor(math.log2(x.size / 4.5)))
    nperseg = int(min(nperseg, x.size))
    f, pxx = signal.welch(x, sample_rate, nperseg=nperseg)
    _, pyy = signal.welch(y, sample_rate, nperseg=nperseg)
    _, pxy = signal.csd(x, y, sample_rate, nperseg=nperseg)
    if not np.any(pxx > 0):
        raise DataError("the excitation is constant: no frequency is excited", "excitation")
    # The lowest bins carry the largest leakage bias (1-3 % at 5-8 resolutions for a
    # slowly decaying frame mode): keep 8 resolutions and above.
    keep = (f >= 8 * f[1]) & (pxx >= 1e-3 * pxx.max())
    if f_range is not None:
        lo, hi = _check_range(f_range)
        keep &= (f >= lo) & (f <= hi)
    keep &= pyy > 0
    h = pxy[keep] / pxx[keep]
    coh = np.abs(pxy[keep]) ** 2 / (pxx[keep] * pyy[keep])
    averages = 1 + (x.size - nperseg) // (nperseg - nperseg // 2)
    return FrequencyResponse(
        f[keep], h.astype(np.complex128), np.clip(coh, 0.0, 1.0), int(averages)
    )


def _check_range(f_range: Any, name: str = "f_range") -> tuple[float, float]:
    try:
        lo, hi = (float(v) for v in f_range)
    except (TypeError, ValueError):
        raise DataError(f"{name} = {f_range!r} must be two frequencies (Hz)", name) from None
    if not (math.isfinite(lo) and math.isfinite(hi) and 0 <= lo < hi):
        raise DataError(f"{name} = {f_range!r} must satisfy 0 <= low < high (Hz)", name)
    return lo, hi


def _sample_rate(time: FloatArray) -> float:
    steps = np.diff(time)
    if np.any(steps <= 0):
        i = int(np.flatnonzero(steps <= 0)[0])
        raise DataError(
            f"time must be strictly increasing: time[{i}] = {time[i]!r} is followed by "
            f"time[{i + 1}] = {time[i + 1]!r}",
            "time",
        )
    mean = (time[-1] - time[0]) / (time.size - 1)
    if np.any(np.abs(steps - mean) > 1e-3 * mean):
        raise DataError(
            f"time must be uniformly sampled (every interval within 0.1 % of {mean:g} s), "
            "as a data acquisition records it",
            "time",
        )
    return 1.0 / mean


def _coherence_weights(
    coherence: FloatArray | None, averages: int | None = None, span: int = 5
) -> FloatArray | None:
    """Weights ∝ 1/(random error of H1) ∝ sqrt(γ² / (1 - γ²)), mean 1.

    The coherence is first averaged over ``2 span + 1`` neighbouring frequencies: one
    bin's coherence estimate is correlated with that bin's error of H1, and weighting by
    it directly would bias the fit. With the number of averages ``n_d``, frequencies
    whose coherence is below the 95 % significance level of zero coherence get no
    weight, and the rest is corrected for the estimate's upward bias,
    ``(n_d γ² - 1) / (n_d - 1)`` (pure noise gives γ² ≈ 1/n_d, not 0).
    """
    if coherence is None:
        return None
    g = np.clip(np.asarray(coherence, dtype=np.float64), 0.0, 1.0)
    if g.size > 2 * span:
        kernel = np.ones(2 * span + 1)
        g = np.convolve(g, kernel, mode="same") / np.convolve(np.ones_like(g), kernel, "same")
    significant = np.ones(g.size, dtype=bool)
    if averages is not None and averages > 1:
        # Coherence below the 95 % significance level of zero coherence, 1 - 0.05^(1/(n-1)),
        # is indistinguishable from noise: no weight.
        significant = g > 1.0 - 0.05 ** (1.0 / (averages - 1))
        g = (averages * g - 1.0) / (averages - 1.0)
    g = np.clip(g, 0.0, 0.999)
    w = np.where(significant, np.sqrt(g / (1.0 - g)), 0.0)
    mean = float(w.mean())
    if not mean > 0:
        raise DataError(
            "the coherence is at the noise floor at every frequency: the response does not "
            "follow the excitation (no signal, or the wrong channels)",
            "coherence",
        )
    return w / mean


@dataclass
class _Data:
    f: FloatArray
    h: ComplexArray
    weights: FloatArray  # mean 1
    coherence: FloatArray | None
    random_error: FloatArray | None
    series: tuple[FloatArray, FloatArray, FloatArray, float] | None
    where: str


def _data(
    spectrum: tuple[Any, Any, Any, Any],
    record: tuple[Any, Any, Any],
    weights: Any,
    f_range: Any,
    nperseg: int | None,
    method: str,
) -> _Data:
    """Validate the measured data and bring them to (f, H, weights)."""
    frequencies, frf, coherence, averages = spectrum
    time, excitation, response = record
    if time is not None or excitation is not None or response is not None:
        if frequencies is not None or frf is not None:
            raise DataError(
                "give either frequencies and frf, or time, excitation and response, not both",
                "frequencies",
            )
        for name, value in (("time", time), ("excitation", excitation), ("response", response)):
            if value is None:
                raise DataError(
                    f"{name} is missing: time series need time, excitation and response", name
                )
        if weights is not None or coherence is not None:
            raise DataError(
                "weights and coherence apply to an FRF; time series are weighted by the "
                "coherence of their H1 estimate",
                "weights" if weights is not None else "coherence",
            )
        t = _real_vector(time, "time", 64)
        x = _real_vector(excitation, "excitation", 64)
        y = _real_vector(response, "response", 64)
        for name, arr in (("excitation", x), ("response", y)):
            if arr.size != t.size:
                raise DataError(
                    f"{name} has {arr.size} samples but time has {t.size}: mismatched lengths",
                    name,
                )
        fs = _sample_rate(t)
        est = h1_estimate(x, y, fs, nperseg=nperseg, f_range=f_range)
        keep = est.values != 0
        f, h = est.frequencies[keep], est.values[keep]
        coh = est.coherence[keep] if est.coherence is not None else None
        eps = est.random_error()
        eps = eps[keep] if eps is not None else None
        series = (t, x, y, fs)
        where = "the H1 estimate of the time series"
        w = _coherence_weights(coh, est.averages) if coh is not None else np.ones(f.size)
        return _Data(f, h, w, coh, eps, series, where)
    if method == "time":
        raise ModelError("method = 'time' needs time series (time, excitation, response)", "method")
    if frequencies is None or frf is None:
        raise DataError(
            "no data: give frequencies and frf, or time, excitation and response",
            "frequencies" if frequencies is None else "frf",
        )
    f = _real_vector(frequencies, "frequencies")
    h = _complex_vector(frf, "frf")
    if f.size != h.size:
        raise DataError(
            f"frf has {h.size} values but frequencies has {f.size}: mismatched lengths", "frf"
        )
    _check_frequencies(f)
    extra: dict[str, FloatArray] = {}
    for name, value in (("coherence", coherence), ("weights", weights)):
        if value is None:
            continue
        arr = _real_vector(value, name)
        if arr.size != f.size:
            raise DataError(
                f"{name} has {arr.size} values but frequencies has {f.size}: mismatched lengths",
                name,
            )
        if name == "coherence" and np.any((arr < 0) | (arr > 1)):
            raise DataError("coherence must lie in [0, 1]", name)
        if name == "weights" and (np.any(arr < 0) or not np.any(arr > 0)):
            raise DataError("weights must be >= 0 and not all zero", name)
        extra[name] = arr
    if averages is not None and (
        isinstance(averages, bool) or not isinstance(averages, (int, np.integer)) or averages < 1
    ):
        raise DataError(f"averages = {averages!r} must be an integer >= 1", "averages")
    keep = np.ones(f.size, dtype=bool)
    if f_range is not None:
        lo, hi = _check_range(f_range)
        keep = (f >= lo) & (f <= hi)
    f, h = f[keep], h[keep]
    coh = extra["coherence"][keep] if "coherence" in extra else None
    w = _coherence_weights(coh, averages) if coh is not None else np.ones(f.size)
    if "weights" in extra:
        w = w * extra["weights"][keep]
        if not np.any(w > 0):
            raise DataError("weights are zero at every fitted frequency", "weights")
    w = w / w.mean() if w.size else w
    eps = None
    if coh is not None and averages is not None:
        eps = FrequencyResponse(f, h, coh, int(averages)).random_error()
    return _Data(f, h, w, coh, eps, None, "frequencies")


def _check_passive(h: ComplexArray, kind: str) -> None:
    # A driving-point receptance of a passive system has Im H <= 0 with exp(+iωt)
    # (the power -ω Im H |F|² flows in); an accelerance, Im A >= 0.
    sign = -1.0 if kind == "receptance" else 1.0
    wrong = np.mean(sign * h.imag < 0)
    if wrong > 0.5:
        other = "accelerance" if kind == "receptance" else "receptance"
        kind_hint = (
            f"if the data are {other}s ({_KIND_WORDS[other]}), pass kind={other!r} "
            f"(command line: --kind {other})"
        )
        convention = (
            "if they are the exp(-iωt) convention (or have a sign error): pantors uses "
            "H = Y(s)/F(s) at s = iω, pass np.conj(frf) (or -frf)"
        )
        head = (
            f"frf: the driving-point {kind} has the wrong sign of its imaginary part at "
            f"{100 * wrong:.0f} % of the frequencies"
        )
        # Both a wrong kind (a factor -ω²) and the conjugate flip the sign of Im; only the
        # kind flips Re too: a driving-point receptance has Re > 0 below its first mode
        # and Re < 0 above its last, an accelerance the opposite.
        looks = _looks_like(h)
        if looks == other:
            message = (
                f"{head}; it looks like {_a(other)} ({_KIND_WORDS[other]}), not "
                f"{_a(kind)}: pass kind={other!r} (command line: --kind {other})"
            )
        elif looks == kind:
            message = (
                f"{head}; it looks like the exp(-iωt) convention (or a sign error). pantors "
                f"uses H = Y(s)/F(s) at s = iω: pass np.conj(frf) (or -frf); {kind_hint}"
            )
        else:
            message = f"{head}: {kind_hint}; {convention}"
        raise DataError(message, "frf")


def _a(kind: str) -> str:
    return f"an {kind}" if kind == "accelerance" else f"a {kind}"


_KIND_WORDS = {
    "receptance": "displacement per force, m/N",
    "accelerance": "acceleration per force, m/s² per N",
}


def _looks_like(h: ComplexArray) -> str | None:
    """ "receptance" or "accelerance" from the signs of Re h at the two ends of the band
    (the frequencies increase), or None when the ends do not agree on one kind."""
    n = max(3, h.size // 10)
    low, high = np.sign(np.median(h.real[:n])), np.sign(np.median(h.real[-n:]))
    if low > 0 and high < 0:
        return "receptance"
    if low < 0 and high > 0:
        return "accelerance"
    return None


def read_csv(
    path: str | os.PathLike[str],
) -> FrequencyResponse | tuple[FloatArray, FloatArray, FloatArray]:
    """Read ``frequency_hz, re, im`` (an FRF, optionally with ``coherence``) or
    ``time, excitation, response`` columns (any order; other columns are ignored).

    Lines starting with ``#`` are comments; ``# averages = n`` gives the number of
    averages of the FRF's coherence. Returns a :class:`FrequencyResponse` or the tuple
    ``(time, excitation, response)``.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise DataError(f"cannot read {str(path)!r}: {exc.strerror or exc}", str(path)) from exc
    lines = [line for line in text.splitlines() if line.strip() and line.lstrip()[0] != "#"]
    rows = list(csv.reader(lines))
    averages = None
    for line in text.splitlines():
        key, sep, value = line.lstrip("# ").partition("=")
        if line.lstrip().startswith("#") and sep and key.strip().lower() == "averages":
            try:
                averages = int(value.strip())
            except ValueError:
                raise DataError(
                    f"{str(path)!r}: '{line.strip()}' must give an integer number of averages",
                    "averages",
                ) from None
    if not rows:
        raise DataError(f"{str(path)!r} is empty", str(path))
    header = [h.strip().lower() for h in rows[0]]
    layouts = (("frequency_hz", "re", "im"), ("time", "excitation", "response"))
    layout = next((lay for lay in layouts if all(c in header for c in lay)), None)
    if layout is None:
        raise DataError(
            f"{str(path)!r}: the header {rows[0]!r} must name the columns frequency_hz, re, "
            "im (an FRF) or time, excitation, response (time series)",
            str(path),
        )
    if layout[0] == "frequency_hz" and "coherence" in header:
        layout = (*layout, "coherence")
    cols: dict[str, list[float]] = {c: [] for c in layout}
    index = {c: header.index(c) for c in layout}
    for line_no, row in enumerate(rows[1:], start=2):
        for c in layout:
            try:
                cols[c].append(float(row[index[c]]))
            except (IndexError, ValueError):
                value = row[index[c]] if index[c] < len(row) else "(missing)"
                raise DataError(
                    f"{str(path)!r}, data row {line_no - 1}: column {c!r} = {value!r} is not a "
                    "number",
                    c,
                ) from None
    arrays = {c: np.asarray(v, dtype=np.float64) for c, v in cols.items()}
    if layout[0] == "frequency_hz":
        for c in layout:
            _real_vector(arrays[c], c)
        return FrequencyResponse(
            arrays["frequency_hz"],
            arrays["re"] + 1j * arrays["im"],
            arrays.get("coherence"),
            averages,
        )
    return arrays["time"], arrays["excitation"], arrays["response"]
