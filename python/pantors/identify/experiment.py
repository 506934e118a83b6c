"""A simulated shaker test of a chain model (:func:`excitation_experiment`).

Exact first-order-hold discretisation of the chain's state space, oversampled, with
sensor noise; the record is an :class:`Experiment`.
"""

from __future__ import annotations

import math
import os
import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import PantorsWarning
from .errors import DataError, ModelError
from .fit import fit_pantograph
from .frf import _check_range, h1_estimate
from .model import (
    INPUTS,
    KINDS,
    ComplexArray,
    FloatArray,
    _check_choice,
    _frf,
    _input_index,
    _modes,
    _output_index,
    _params_from,
    _section,
    _state_matrix,
)
from .result import IdentificationResult

#: Signals of :func:`excitation_experiment`.
EXCITATIONS: tuple[str, ...] = ("random", "sine_sweep")


_BAND_MARGIN = 1.25  # a simulated test excites f_range widened by this factor each side


def _state_space(
    p: FloatArray, n: int, inp: str, out: int, kind: str
) -> tuple[FloatArray, FloatArray, FloatArray, float]:
    """(A, B, C, D) of excitation -> response, in the sense of :func:`_frf`."""
    a = _state_matrix(p, n)
    b_f = np.zeros(2 * n)
    if inp == "base":
        b_f[2 * n - 1] = 1.0 / p[n - 1]
        # The roof acts as k u + c u': with z = x - B_f c u the input derivative drops out.
        b = a @ b_f * p[3 * n - 1] + b_f * p[2 * n - 1]
    else:
        j = _input_index(inp, n)
        b_f[n + j] = 1.0 / p[j]
        b = b_f
    if kind == "accelerance" and inp != "base":
        c = a[n + out].copy()
        d = float(b_f[n + out])
    else:
        c = np.zeros(2 * n)
        c[out] = 1.0
        d = 0.0
    return a, b, c, d


def _simulate(
    a: FloatArray, b: FloatArray, c: FloatArray, d: float, u: FloatArray, h: float
) -> FloatArray:
    """Response from rest to the input ``u`` sampled every ``h`` s, taken as piecewise
    linear between samples (exact first-order-hold discretisation, mode by mode)."""
    from scipy import signal

    lam, vec = np.linalg.eig(a)
    if np.linalg.cond(vec) > 1e8:  # defective (repeated) eigenvalues: general path
        system = signal.StateSpace(a, b[:, None], c[None, :], np.array([[d]]))
        t = h * np.arange(u.size)
        _, y, _ = signal.lsim(system, u, t, interp=True)
        return np.asarray(y, dtype=np.float64)
    bm = np.linalg.solve(vec, b.astype(np.complex128))
    cm = c @ vec
    y = np.zeros(u.size, dtype=np.complex128)
    for j in range(lam.size):
        if abs(cm[j] * bm[j]) == 0.0:
            continue
        z = lam[j] * h
        em1 = np.expm1(z)
        if abs(z) < 1e-4:  # series: avoid cancellation for very slow modes
            g1 = h * (0.5 + z / 6.0 + z * z / 24.0)
            g0 = h * (1.0 + z / 2.0 + z * z / 6.0) - g1
        else:
            g1 = em1 / (lam[j] ** 2 * h) - 1.0 / lam[j]
            g0 = em1 / lam[j] - g1
        y += cm[j] * bm[j] * signal.lfilter([g1, g0], [1.0, -np.exp(z)], u.astype(np.complex128))
    return y.real + d * u


def _check_sweep_rate(p: FloatArray, n: int, band: tuple[float, float], duration: float) -> None:
    """Warn when a logarithmic sweep passes a mode faster than ISO 7626-2 allows,
    216 f² ζ² Hz/min: the response then lags the sweep and the FRF is distorted."""
    lo, hi = band
    for f, zeta in zip(*_modes(p, n)[:2], strict=True):
        if not lo <= f <= hi:
            continue
        rate = f * math.log(hi / lo) / duration * 60.0  # Hz/min at f
        limit = 216.0 * f**2 * zeta**2
        if rate > limit:
            warnings.warn(
                f"the sweep passes the {f:.3g} Hz mode (zeta {zeta:.3g}) at {rate:.3g} Hz/min, "
                f"faster than the {limit:.3g} Hz/min of ISO 7626-2 (216 f² ζ²): the FRF near "
                f"it is distorted; make the sweep at least {rate / limit:.2g} times longer",
                PantorsWarning,
                stacklevel=3,
            )


@dataclass(frozen=True)
class Experiment:
    """A simulated shaker test (from :func:`excitation_experiment`).

    ``excitation`` is the force (N) or the roof displacement (m; roof acceleration for
    ``kind="accelerance"``), ``response`` the displacement (m) or acceleration (m/s²)
    of the ``output`` mass, both with their sensor noise. ``frequencies``, ``frf`` and
    ``coherence`` are the H1 estimate within ``f_range``; ``true_frf`` the exact FRF of
    the model there.
    """

    time: FloatArray
    excitation: FloatArray
    response: FloatArray
    sample_rate: float
    params: dict[str, list[float]]
    input: str
    output: str | int
    kind: str
    signal: str
    f_range: tuple[float, float]
    noise: float
    frequencies: FloatArray
    frf: ComplexArray
    coherence: FloatArray
    averages: int
    true_frf: ComplexArray

    @property
    def n_masses(self) -> int:
        return len(self.params["masses"])

    def fit(self, *, use: str = "frf", **kwargs: Any) -> IdentificationResult:
        """:func:`fit_pantograph` on this record: ``use="frf"`` fits the H1 estimate (with
        coherence weights), ``use="time"`` starts from the time series."""
        kwargs.setdefault("n_masses", self.n_masses)
        common = {"input": self.input, "output": self.output, "kind": self.kind}
        if use == "time":
            kwargs.setdefault("f_range", self.f_range)
            series = {"time": self.time, "excitation": self.excitation}
            return fit_pantograph(**series, response=self.response, **common, **kwargs)
        if use != "frf":
            raise ModelError(f"use = {use!r} is invalid: 'frf' or 'time'", "use")
        kwargs.setdefault("coherence", self.coherence)
        kwargs.setdefault("averages", self.averages)
        return fit_pantograph(self.frequencies, self.frf, **common, **kwargs)

    def to_csv(self, path: str | os.PathLike[str], which: str = "time") -> Path:
        """Write ``time, excitation, response`` (``which="time"``) or ``frequency_hz, re,
        im, coherence`` (``which="frf"``, with a ``# averages = n`` comment line), as
        :func:`read_csv` and ``pantors identify`` read them."""
        path = Path(path)
        comment = []
        if which == "time":
            header = ("time", "excitation", "response")
            cols: tuple[FloatArray, ...] = (self.time, self.excitation, self.response)
        elif which == "frf":
            comment = [f"# averages = {self.averages}"]
            header = ("frequency_hz", "re", "im", "coherence")
            cols = (self.frequencies, self.frf.real, self.frf.imag, self.coherence)
        else:
            raise ModelError(f"which = {which!r} is invalid: 'time' or 'frf'", "which")
        rows = (",".join(repr(float(v)) for v in row) for row in zip(*cols, strict=True))
        path.write_text("\n".join([*comment, ",".join(header), *rows]) + "\n", "utf-8")
        return path


def excitation_experiment(
    params: Mapping[str, Any] | IdentificationResult | None = None,
    excitation: str = "random",
    *,
    input_point: str = "force_strip",
    output: str | int = "strip",
    kind: str = "receptance",
    duration: float = 300.0,
    sample_rate: float = 200.0,
    f_range: tuple[float, float] = (0.2, 30.0),
    amplitude: float | None = None,
    noise: float = 0.02,
    input_noise: float = 0.0,
    seed: int | None = 0,
    oversample: int = 16,
    nperseg: int | None = None,
) -> Experiment:
    """Simulate a shaker test of a chain model, with sensor noise.

    The excitation is generated on a grid ``oversample`` times finer than the
    acquisition, the response is computed from rest by exact first-order-hold
    discretisation of the chain's state space, and both are then sampled at
    ``sample_rate`` (what an acquisition with anti-alias filters records). White
    Gaussian sensor noise is added to the response with a standard deviation of
    ``noise`` times the response RMS (and ``input_noise`` times the excitation RMS to
    the excitation).

    Args:
        params: the model, a ``[pantograph]`` section, an IdentificationResult, or None
            for the paper's Table 2.
        excitation: ``"random"`` (Gaussian noise band-limited by a Butterworth band-pass)
            or ``"sine_sweep"`` (a logarithmic sweep, 1 % tapered ends), each covering
            ``f_range`` widened by a factor 1.25 at both ends (clear of band-edge bias).
            A sweep that passes a mode faster than ISO 7626-2's 216 f² ζ² Hz/min warns
            (:class:`~pantors.PantorsWarning`): the FRF near it would be distorted.
        input_point: ``"force_strip"``, ``"force_frame"`` or ``"base"`` (roof motion).
        output: ``"strip"``, ``"head"``, ``"frame"`` or a mass index.
        kind: ``"receptance"`` (displacement response) or ``"accelerance"``
            (acceleration response; with ``"base"`` the roof channel is then its
            acceleration).
        duration: s; sample_rate: Hz; f_range: (low, high) Hz, below Nyquist.
        amplitude: RMS of a random excitation or peak of a sweep; default 10 N for a
            force, 1 mm for a roof motion.
        noise, input_noise: sensor noise relative to each channel's RMS.
        seed: random seed (None: unseeded).
        nperseg: Welch segment of the convenience FRF (see :func:`h1_estimate`).

    Returns:
        An :class:`Experiment` with the time series and the H1 estimate.
    """
    from scipy import signal

    n, p = _params_from(params)
    _check_choice(excitation, EXCITATIONS, "excitation")
    _check_choice(input_point, INPUTS, "input_point")
    _check_choice(kind, KINDS, "kind")
    out = _output_index(output, n)
    for name, value in (("duration", duration), ("sample_rate", sample_rate)):
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise DataError(f"{name} = {value!r} must be a finite number > 0", name)
    lo, hi = _check_range(f_range)
    if lo <= 0 or hi >= 0.5 * sample_rate:
        raise DataError(
            f"f_range = {f_range!r} must lie in (0, {0.5 * sample_rate:g}) Hz: above 0 and "
            "below the Nyquist frequency",
            "f_range",
        )
    for name, value in (("noise", noise), ("input_noise", input_noise)):
        if not (math.isfinite(value) and value >= 0):
            raise DataError(f"{name} = {value!r} must be a finite number >= 0", name)
    n_samples = round(duration * sample_rate)
    if n_samples < 256:
        raise DataError(
            f"duration * sample_rate = {n_samples} samples: at least 256 are needed", "duration"
        )
    if not isinstance(oversample, int) or oversample < 1:
        raise DataError(f"oversample = {oversample!r} must be an integer >= 1", "oversample")
    if amplitude is None:
        amplitude = 1e-3 if input_point == "base" else 10.0
    rng = np.random.default_rng(seed)
    q = oversample
    fine_rate = sample_rate * q
    t_fine = np.arange(n_samples * q) / fine_rate
    # Excite a little beyond f_range, so that the FRF inside it is clear of the
    # band-edge bias of the H1 estimate.
    ex_lo, ex_hi = lo / _BAND_MARGIN, min(hi * _BAND_MARGIN, 0.45 * sample_rate)
    if excitation == "random":
        white = rng.standard_normal(t_fine.size)
        sos = signal.butter(4, [ex_lo, ex_hi], btype="bandpass", fs=fine_rate, output="sos")
        u = signal.sosfiltfilt(sos, white)
        u *= amplitude / np.std(u)
    else:
        u = amplitude * signal.chirp(
            t_fine, ex_lo, t_fine[-1], ex_hi, method="logarithmic", phi=-90
        )
        u *= signal.windows.tukey(t_fine.size, 0.02)
        _check_sweep_rate(p, n, (ex_lo, ex_hi), float(t_fine[-1]))
    a, b, c, d = _state_space(p, n, input_point, out, kind)
    y = _simulate(a, b, c, d, u, 1.0 / fine_rate)[::q]
    x = u[::q].copy()
    t = t_fine[::q].copy()
    y = y + noise * np.std(y) * rng.standard_normal(y.size)
    x = x + input_noise * np.std(x) * rng.standard_normal(x.size)
    est = h1_estimate(x, y, sample_rate, nperseg=nperseg, f_range=(lo, hi))
    true, _ = _frf(p, n, 2 * np.pi * est.frequencies, input_point, out, kind)
    section = _section(p, n)
    return Experiment(
        time=t,
        excitation=x,
        response=y,
        sample_rate=float(sample_rate),
        params={k: section[k] for k in ("masses", "stiffnesses", "dampings")},
        input=input_point,
        output=output,
        kind=kind,
        signal=excitation,
        f_range=(lo, hi),
        noise=float(noise),
        frequencies=est.frequencies,
        frf=est.values,
        coherence=est.coherence if est.coherence is not None else np.ones(len(est)),
        averages=int(est.averages or 1),
        true_frf=true,
    )
