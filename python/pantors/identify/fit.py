"""The least-squares fit of the chain to an FRF (:func:`fit_pantograph`).

Log parameters with an analytic Jacobian, residuals relative to a smoothed magnitude,
a multi-start search, the covariance and the identifiability checks, and the optional
refinement on the time series (``method="time"``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import DataError, FitError, ModelError
from .frf import _check_passive, _data
from .model import (
    INPUTS,
    KINDS,
    ComplexArray,
    FloatArray,
    _check_choice,
    _check_n,
    _frf,
    _frf_unit,
    _input_index,
    _modes,
    _output_index,
    _output_name,
    _param_names,
    _params_from,
    _state_matrix,
    _template,
)
from .result import IdentificationResult

#: Fewest frequencies a fit accepts.
MIN_FREQUENCIES = 8


#: Residual weightings of :func:`fit_pantograph`.
WEIGHTINGS: tuple[str, ...] = ("smoothed", "relative", "none")


METHODS: tuple[str, ...] = ("frf", "time")


_FTOL = 1e-8  # relative change of the cost that ends a local fit


_XTOL = 1e-8


_LOG_BOUND = math.log(1e3)  # the fit stays within a factor 1000 of its scaled start


_SMOOTH_WIDTH = math.log(1.03)  # +-3 % in frequency for the smoothed magnitude


def _trf_fit(problem: Any, x0: Any, lower: Any, upper: Any, max_nfev: int) -> Any:
    """scipy's bounded trust-region least squares on a problem with .residual and .jacobian."""
    from scipy.optimize import least_squares

    return least_squares(
        problem.residual,
        x0,
        jac=problem.jacobian,
        bounds=(lower, upper),
        method="trf",
        x_scale=1.0,
        ftol=_FTOL,
        xtol=_XTOL,
        gtol=1e-10,
        max_nfev=max_nfev,
    )


def _smoothed_magnitude(f: FloatArray, h: ComplexArray) -> FloatArray:
    """|h| averaged (in log) over +-3 % in frequency: the relative-residual scale."""
    logf = np.log(f)
    logm = np.log(np.abs(h))
    lo = np.searchsorted(logf, logf - _SMOOTH_WIDTH, side="left")
    hi = np.searchsorted(logf, logf + _SMOOTH_WIDTH, side="right")
    csum = np.concatenate([[0.0], np.cumsum(logm)])
    return np.exp((csum[hi] - csum[lo]) / (hi - lo))


@dataclass
class _Problem:
    n: int
    omega: FloatArray
    measured: ComplexArray
    inp: str
    out: int
    kind: str
    weights: FloatArray  # per frequency, mean 1
    scale: FloatArray  # per frequency: the magnitude the error is relative to
    free: NDArray[np.intp]
    base: FloatArray  # full parameter vector (fixed values in place)

    def full(self, theta: FloatArray) -> FloatArray:
        p = self.base.copy()
        p[self.free] = np.exp(theta)
        return p

    def model(self, theta: FloatArray) -> ComplexArray:
        return _frf(self.full(theta), self.n, self.omega, self.inp, self.out, self.kind)[0]

    def residual(self, theta: FloatArray) -> FloatArray:
        err = (self.model(theta) - self.measured) * (self.weights / self.scale)
        return np.concatenate([err.real, err.imag])

    def jacobian(self, theta: FloatArray) -> FloatArray:
        p = self.full(theta)
        _, dh = _frf(p, self.n, self.omega, self.inp, self.out, self.kind, jacobian=True)
        assert dh is not None
        dj = dh[:, self.free] * (p[self.free] * (self.weights / self.scale)[:, None])
        return np.concatenate([dj.real, dj.imag])

    def subset(self, index: NDArray[np.intp]) -> _Problem:
        """The same problem on some of the frequencies."""
        return _Problem(
            self.n,
            self.omega[index],
            self.measured[index],
            self.inp,
            self.out,
            self.kind,
            self.weights[index],
            self.scale[index],
            self.free,
            self.base,
        )

    def rms(self, cost: float) -> float:
        """The RMS relative error of a fit of least-squares cost ``cost``."""
        return math.sqrt(2.0 * cost / float(np.sum(self.weights**2)))

    def screen(self, theta: FloatArray) -> float:
        """A smooth global measure: weighted |log(H_model / H_measured)|²."""
        with np.errstate(all="ignore"):
            ratio = np.log(self.model(theta) / self.measured)
        value = float(np.sum(self.weights**2 * np.abs(ratio) ** 2))
        return value if math.isfinite(value) else math.inf


def _parse_fixed(
    fixed: Mapping[str, float] | Sequence[str] | None, n: int, start: FloatArray
) -> dict[int, float]:
    names = _param_names(n)
    if fixed is None:
        return {}
    if isinstance(fixed, str):
        fixed = [fixed]
    items = fixed.items() if isinstance(fixed, Mapping) else ((k, None) for k in fixed)
    out: dict[int, float] = {}
    for key, value in items:
        if key not in names:
            raise ModelError(
                f"fixed: unknown parameter {key!r}; the {n}-mass chain has {', '.join(names)}",
                "fixed",
            )
        j = names.index(key)
        v = start[j] if value is None else value
        try:
            v = float(v)
        except (TypeError, ValueError):
            raise ModelError(f"fixed[{key!r}] = {value!r} must be a number", "fixed") from None
        low_ok = v >= 0 if key[0] == "c" else v > 0
        if not (math.isfinite(v) and low_ok):
            need = ">= 0" if key[0] == "c" else "> 0"
            raise ModelError(f"fixed[{key!r}] = {v!r} must be finite and {need}", "fixed")
        out[j] = v
    return out


def _scaled_start(prob: _Problem, start: FloatArray, force: bool) -> FloatArray:
    """Scale the start's free parameters in frequency (k·β², c·β) and level (·α) to the
    data; returns log parameters of the free ones."""
    n = prob.n
    theta0 = np.log(np.maximum(start[prob.free], 1e-12))
    kind_of = np.array([0] * n + [2] * n + [1] * n)[prob.free]  # power of β
    fixed_idx = [j for j in range(3 * n) if j not in set(prob.free.tolist())]
    best, best_cost = theta0, prob.screen(theta0)
    logm = np.log(np.abs(prob.measured))
    for beta in np.exp(np.linspace(math.log(0.2), math.log(5.0), 41)):
        theta = theta0 + kind_of * math.log(beta)
        if force:
            with np.errstate(all="ignore"):
                model = np.log(np.abs(prob.model(theta)))
            if not np.all(np.isfinite(model)):
                continue
            theta = theta + float(np.median(model - logm))  # the chain scales as 1/α
        elif fixed_idx:
            powers = np.array([0] * n + [2] * n + [1] * n)
            ref = np.log(np.maximum(start, 1e-12)) + powers * math.log(beta)
            vals = np.log(np.maximum(prob.base[fixed_idx], 1e-12))
            theta = theta + float(np.mean(vals - ref[fixed_idx]))
        cost = prob.screen(theta)
        if cost < best_cost:
            best, best_cost = theta, cost
    return best


@dataclass
class _Fit:
    theta: FloatArray
    cost: float
    status: int
    message: str
    nfev: int
    start: FloatArray


def _least_squares(
    prob: _Problem,
    starts: Sequence[FloatArray],
    center: FloatArray,
    max_nfev: int,
    good_rms: float = math.inf,
    stop: bool = True,
) -> list[_Fit]:
    """Local fits from each start in turn (bounded within a factor 1000 of ``center``).

    With ``stop``, the loop ends (after at least three fits) once two converged fits
    agree on the best cost and that fit's RMS relative error is within ``good_rms``.
    """
    lower, upper = center - _LOG_BOUND, center + _LOG_BOUND
    fits: list[_Fit] = []
    for x0 in starts:
        x0 = np.clip(x0, lower + 1e-9, upper - 1e-9)
        try:
            sol = _trf_fit(prob, x0, lower, upper, max_nfev)
        except (np.linalg.LinAlgError, ValueError) as exc:
            fits.append(_Fit(x0, math.inf, -1, f"least squares failed: {exc}", 0, x0))
            continue
        cost = float(sol.cost) if np.isfinite(sol.cost) else math.inf
        fits.append(_Fit(sol.x, cost, int(sol.status), str(sol.message), int(sol.nfev), x0))
        if not stop or len(fits) < 3:  # at least three full fits: a second minimum?
            continue
        costs = sorted(f.cost for f in fits if f.status > 0)
        if (
            len(costs) >= 2
            and costs[1] - costs[0] <= 1e-6 * max(costs[0], 1e-300)
            and prob.rms(costs[0]) <= good_rms
        ):
            break
    return fits


def _correlation_factor(resid: FloatArray, split: bool, lags: int = 10) -> float:
    """Variance inflation for residuals correlated along the frequency (or time) axis.

    Neighbouring H1 bins are correlated (the Hann window's overlap, leakage), so they
    carry less information than as many independent points: the long-run variance
    ``1 + 2 Σ (1 - k/(L+1)) ρ_k`` (Bartlett weights, ρ_k the autocorrelation of the
    residuals at lag k, real and imaginary parts pooled) scales the covariance.
    """
    half = resid.size // 2
    parts = (resid[:half], resid[half:]) if split else (resid,)
    total = sum(float(part @ part) for part in parts)
    if total <= 0:
        return 1.0
    lags = max(0, min(lags, parts[0].size // 10))
    factor = 1.0
    for k in range(1, lags + 1):
        rho = sum(float(part[:-k] @ part[k:]) for part in parts) / total
        factor += 2.0 * (1.0 - k / (lags + 1)) * rho
    return max(1.0, factor)


def _covariance(
    jac: FloatArray, resid: FloatArray, split: bool = True
) -> tuple[FloatArray, FloatArray, FloatArray, float]:
    """``s² (JᵀJ)⁻¹`` (pseudo-inverse; infinite along directions the data do not see),
    inflated for correlated residuals; also the singular values and vectors of J.

    ``split``: the residual is [real parts, imaginary parts] of a complex sequence.
    """
    m, p = jac.shape
    dof = max(m - p, 1)
    s2 = float(resid @ resid) / dof * _correlation_factor(resid, split)
    _, sv, vt = np.linalg.svd(jac, full_matrices=False)
    tiny = sv <= sv[0] * 1e-10 if sv.size else np.array([], dtype=bool)
    inv = np.where(tiny, 0.0, 1.0 / np.where(tiny, 1.0, sv) ** 2)
    cov = (vt.T * inv) @ vt * s2
    if np.any(tiny):
        null = vt[tiny]
        affected = np.any(np.abs(null) > 1e-6, axis=0)
        cov[np.ix_(affected, affected)] = np.inf
    return cov, sv, vt, s2


def fit_pantograph(
    frequencies: ArrayLike | None = None,
    frf: ArrayLike | None = None,
    *,
    coherence: ArrayLike | None = None,
    averages: int | None = None,
    time: ArrayLike | None = None,
    excitation: ArrayLike | None = None,
    response: ArrayLike | None = None,
    n_masses: int | None = None,
    input: str = "force_strip",
    output: str | int = "strip",
    kind: str = "receptance",
    fixed: Mapping[str, float] | Sequence[str] | None = None,
    initial: Mapping[str, Any] | IdentificationResult | None = None,
    weights: ArrayLike | None = None,
    weighting: str = "smoothed",
    f_range: tuple[float, float] | None = None,
    nperseg: int | None = None,
    method: str = "frf",
    n_starts: int = 6,
    seed: int = 0,
    max_nfev: int = 400,
    poor_threshold: float = 0.10,
    max_rms_error: float = 0.25,
    allow_poor_fit: bool = False,
    static_force: float | None = None,
    aero_coefficient: float | None = None,
) -> IdentificationResult:
    """Fit the n-mass chain to a measured FRF or to excitation/response time series.

    Give either ``frequencies`` (Hz, > 0, strictly increasing) and ``frf`` (complex), or
    ``time``, ``excitation`` and ``response`` (uniformly sampled; the FRF is the H1
    estimate and each frequency is weighted by its coherence).

    Args:
        coherence: of a measured FRF (optional): weights ∝ sqrt(γ²/(1-γ²)), i.e. the
            inverse of the H1 random error; with ``averages`` (the number of averaged
            segments) the summary also gives the RMS error that noise alone explains.
        n_masses: 1-6 (2 or 3 for real pantographs); default that of ``initial``, or 3.
        input: ``"force_strip"``, ``"force_frame"`` or ``"base"`` (roof motion; then
            fix at least one parameter: a ratio does not fix the scale).
        output: ``"strip"``, ``"head"``, ``"frame"`` or a mass index.
        kind: ``"receptance"`` (m/N) or ``"accelerance"`` (m/s²/N); for ``"base"`` the
            FRF is the transmissibility whichever the kind.
        fixed: parameters held at known values, ``{"c2": 0.11}``, or names (held at
            ``initial``'s values). Names: ``m1..mn``, ``k1..kn``, ``c1..cn``.
        initial: starting model (a ``[pantograph]`` section or a previous result);
            default the paper's Table 2 (3 masses), the EN 50318 pair (2 masses), or a
            generic chain, scaled to the data in frequency and level.
        weights: per-frequency weights (>= 0) of an FRF, multiplying the coherence ones.
        weighting: the scale of the relative residual: ``"smoothed"`` (|H| smoothed
            over ±3 % in frequency; default), ``"relative"`` (|H| itself) or ``"none"``
            (absolute residual, divided by the RMS of |H|). The search uses the measured
            |H|, a final pass the fitted one (no bias towards points that noise makes
            small).
        f_range: (low, high) Hz: fit only these frequencies.
        nperseg: Welch segment for time series (see :func:`h1_estimate`).
        method: ``"frf"``, or ``"time"`` (time series only: the FRF fit is refined by
            least squares on the simulated response, from rest).
        n_starts: local fits from the best of a random screening around the start.
        seed: for the random starts (reproducible).
        max_nfev: evaluations per local fit; fewer than needed -> :class:`FitError`.
        poor_threshold: relative std above which a parameter is poorly determined.
        max_rms_error: largest acceptable RMS relative error of the fit.
        allow_poor_fit: return a poor or unconverged fit (flagged in ``notes``) instead
            of raising :class:`FitError`.
        static_force, aero_coefficient: written into ``.pantograph`` (not identified);
            default those of ``initial``, else 54 N and 0.

    Returns:
        An :class:`IdentificationResult`.

    Raises:
        DataError: NaN/inf, too few points, frequencies not strictly increasing,
            mismatched lengths, non-uniform time steps.
        ModelError: nothing to fit, n_masses outside 1-6, unknown input/output/kind, a
            base excitation with no fixed parameter.
        FitError: least squares failed or did not converge, or the RMS relative error
            exceeds ``max_rms_error`` (unless ``allow_poor_fit``).
    """
    _check_choice(input, INPUTS, "input")
    _check_choice(kind, KINDS, "kind")
    _check_choice(weighting, WEIGHTINGS, "weighting")
    _check_choice(method, METHODS, "method")
    n, start = _resolve_start(initial, n_masses)
    out = _output_index(output, n)
    fixed_map = _parse_fixed(fixed, n, start)
    free = np.array([j for j in range(3 * n) if j not in fixed_map], dtype=np.intp)
    if free.size == 0:
        raise ModelError(
            "every parameter is fixed: there is nothing to fit (leave at least one free)",
            "fixed",
        )
    if input == "base" and not fixed_map:
        raise ModelError(
            "a base (roof) excitation gives a transmissibility, a ratio: multiplying every "
            "mass, stiffness and damping by the same factor leaves it unchanged, so the "
            "scale is not identifiable. Fix at least one parameter at a known value, e.g. "
            "fixed={'m1': 12.0}, or measure the FRF from a force",
            "fixed",
        )
    for name, value in (("poor_threshold", poor_threshold), ("max_rms_error", max_rms_error)):
        if not (math.isfinite(value) and value > 0):
            raise ModelError(f"{name} = {value!r} must be a finite number > 0", name)
    if not isinstance(n_starts, int) or n_starts < 1:
        raise ModelError(f"n_starts = {n_starts!r} must be an integer >= 1", "n_starts")
    if not isinstance(max_nfev, int) or max_nfev < 1:
        raise ModelError(f"max_nfev = {max_nfev!r} must be an integer >= 1", "max_nfev")

    data = _data(
        (frequencies, frf, coherence, averages),
        (time, excitation, response),
        weights,
        f_range,
        nperseg,
        method,
    )
    n_min = max(MIN_FREQUENCIES, free.size)
    n_used = int(np.count_nonzero(data.weights > 0))
    if n_used < n_min:
        raise DataError(
            f"{data.where}: {n_used} frequencies (with non-zero weight), but a fit of "
            f"{free.size} free parameters needs at least {n_min}",
            "frequencies" if data.series is None else "time",
        )
    if data.series is None and input != "base" and out == _input_index(input, n):
        _check_passive(data.h, kind)
    f, h, w = data.f, data.h, data.weights
    if weighting == "smoothed":
        scale = _smoothed_magnitude(f, h)
    elif weighting == "relative":
        scale = np.abs(h)
    else:
        scale = np.full(f.size, math.sqrt(float(np.mean(np.abs(h) ** 2))))

    base = start.copy()
    for j, v in fixed_map.items():
        base[j] = v
    prob = _Problem(n, 2 * np.pi * f, h, input, out, kind, w, scale, free, base)
    center = _scaled_start(prob, base, force=input != "base")
    if initial is not None:  # a user's model: also try it as given
        as_given = np.log(np.maximum(base[free], 1e-12))
        if prob.screen(as_given) < prob.screen(center):
            center = as_given
    noise_rms = None
    if data.random_error is not None:
        # What the H1 noise alone gives: E|e|² = 2 ε² per frequency (magnitude and phase).
        noise_rms = math.sqrt(float(np.sum(w**2 * 2 * data.random_error**2) / np.sum(w**2)))
    good_rms = max(0.4 * max_rms_error, 2.0 * (noise_rms or 0.0))
    fits = _search(prob, center, n_starts, seed, max_nfev, good_rms=good_rms)
    good = [fit for fit in fits if math.isfinite(fit.cost)]
    if not good:
        raise FitError("the least-squares fit failed from every start: " + fits[0].message, "frf")
    best = min(good, key=lambda fit: fit.cost)
    alternatives = _alternatives(prob, good, best)
    if weighting != "none":
        # Final pass relative to the *fitted* magnitude: dividing by the measured one
        # favours the points where noise happens to make |H| small (a bias).
        fitted = prob.model(best.theta)
        prob.scale = _smoothed_magnitude(f, fitted) if weighting == "smoothed" else np.abs(fitted)
        final = _least_squares(prob, [best.theta], center, max_nfev, stop=False)[0]
        if math.isfinite(final.cost):
            final.nfev += best.nfev
            best = final
    notes: list[str] = []
    result = _result(
        prob, best, center, len(fits), poor_threshold, fixed_map, data.coherence, notes
    )
    result.method = method
    result.noise_rms_relative_error = noise_rms
    src_static, src_aero = _static_of(initial)
    result.static_force = float(static_force if static_force is not None else src_static)
    result.aero_coefficient = float(aero_coefficient if aero_coefficient is not None else src_aero)
    if method == "time" and data.series is not None:
        _refine_in_time(result, prob, best, center, data.series, max_nfev, poor_threshold)
    _note_alternatives(result, prob, alternatives)
    _finish(result, max_rms_error, allow_poor_fit)
    return result


def _resolve_start(initial: Any, n_masses: int | None) -> tuple[int, FloatArray]:
    if initial is not None:
        n, start = _params_from(initial, "initial")
        if n_masses is not None and _check_n(n_masses, "n_masses") != n:
            raise ModelError(
                f"n_masses = {n_masses} but initial has {n} masses: give one or make them agree",
                "n_masses",
            )
        return n, np.maximum(start, 1e-6)
    n = 3 if n_masses is None else _check_n(n_masses, "n_masses")
    return n, _template(n)


def _static_of(initial: Any) -> tuple[float, float]:
    if isinstance(initial, IdentificationResult):
        return initial.static_force, initial.aero_coefficient
    if isinstance(initial, Mapping):
        table = initial.get("pantograph", initial)
        if isinstance(table, Mapping):
            return float(table.get("static_force", 54.0)), float(table.get("aero_coefficient", 0.0))
    return 54.0, 0.0


def _search(
    prob: _Problem,
    center: FloatArray,
    n_starts: int,
    seed: int,
    max_nfev: int,
    good_rms: float,
) -> list[_Fit]:
    """Multi-start least squares.

    Candidates: ``center`` and a random screening within a factor 8 of it (the smooth
    log-ratio measure on at most 200 frequencies). The centre and the best screened
    candidates are improved by short local fits on those frequencies; full fits then
    run from the best ``n_starts`` of them, best first, and stop once two agree on a
    fit with an RMS relative error within ``good_rms``.
    """
    if n_starts == 1:
        return _least_squares(prob, [center], center, max_nfev)
    rng = np.random.default_rng(seed)
    step = max(1, prob.omega.size // 200)
    sub = prob.subset(np.arange(0, prob.omega.size, step))
    box = math.log(8.0)
    candidates = center + rng.uniform(-box, box, (96 * center.size, center.size))
    costs = np.array([sub.screen(c) for c in candidates])
    promising = [center] + [candidates[i] for i in np.argsort(costs)[: 3 * n_starts]]
    quick = _least_squares(sub, promising, center, max(10, 3 * center.size), stop=False)
    order = sorted(range(len(quick)), key=lambda i: quick[i].cost)
    starts = [quick[i].theta for i in order[:n_starts]]
    return _least_squares(prob, starts, center, max_nfev, good_rms=good_rms)


def _result(
    prob: _Problem,
    fit: _Fit,
    center: FloatArray,
    n_starts: int,
    poor_threshold: float,
    fixed_map: Mapping[int, float],
    coherence: FloatArray | None,
    notes: list[str],
) -> IdentificationResult:
    n = prob.n
    names = _param_names(n)
    p = prob.full(fit.theta)
    resid = prob.residual(fit.theta)
    jac = prob.jacobian(fit.theta)
    cov, sv, vt, _ = _covariance(jac, resid)
    rel = np.sqrt(np.maximum(np.diag(cov), 0.0))
    at_bound = np.abs(np.abs(fit.theta - center) - _LOG_BOUND) < 1e-3
    parameters = {k: float(p[j]) for j, k in enumerate(names)}
    relative_std = dict.fromkeys(names, 0.0)
    std = dict.fromkeys(names, 0.0)
    poor = []
    for i, j in enumerate(prob.free):
        r = float(rel[i]) if np.isfinite(rel[i]) else math.inf
        relative_std[names[j]] = r
        std[names[j]] = r * float(p[j]) if math.isfinite(r) else math.inf
        if not r <= poor_threshold or at_bound[i]:
            poor.append(names[j])
    fitted = prob.model(fit.theta)
    err = np.abs(fitted - prob.measured) / prob.scale
    rms = float(np.sqrt(np.sum(prob.weights**2 * err**2) / np.sum(prob.weights**2)))
    fn, zeta, real = _modes(p, n)
    fn_std, z_std = _mode_std(prob, fit.theta, cov, fn.size)
    cond = float(sv[0] / sv[-1]) if sv.size and sv[-1] > 0 else math.inf
    fixed = tuple(names[j] for j in sorted(fixed_map))
    if prob.inp == "base":
        notes.append(
            "roof excitation: the transmissibility fixes the parameters only relative to "
            f"each other; the scale comes from the fixed parameter(s) {', '.join(fixed)}"
        )
    else:
        unit = _frf_unit(prob.inp, prob.kind)
        notes.append(f"force excitation: the FRF in {unit} fixes the absolute scale")
    if np.any(at_bound):
        hit = [names[prob.free[i]] for i in np.flatnonzero(at_bound)]
        notes.append(
            f"{', '.join(hit)} reached the search bound (a factor 1000 from the start): the "
            "data do not bound it"
        )
    if cond > 1e6:
        v = vt[-1]
        terms = [(v[i], names[j]) for i, j in enumerate(prob.free) if abs(v[i]) > 0.1]
        combo = " ".join(f"{c:+.2f}*ln({name})" for c, name in terms)
        notes.append(
            f"the Jacobian is ill-conditioned (condition number {cond:.3g}): the data hardly "
            f"determine the combination {combo}"
        )
    return IdentificationResult(
        n_masses=n,
        input=prob.inp,
        output=_output_name(prob.out, n),
        kind=prob.kind,
        method="frf",
        parameters=parameters,
        std=std,
        relative_std=relative_std,
        fixed=fixed,
        poorly_determined=tuple(poor),
        poor_threshold=float(poor_threshold),
        natural_frequencies_hz=fn,
        natural_frequencies_std=fn_std,
        damping_ratios=zeta,
        damping_ratios_std=z_std,
        real_poles=real,
        rms_relative_error=rms,
        singular_values=sv,
        condition_number=cond,
        frequencies=prob.omega / (2 * np.pi),
        measured=prob.measured,
        fitted=fitted,
        weights=prob.weights,
        coherence=coherence,
        converged=fit.status > 0,
        n_starts=n_starts,
        nfev=fit.nfev,
        message=fit.message,
        notes=notes,
        covariance=cov,
    )


def _alternatives(
    prob: _Problem, fits: Sequence[_Fit], best: _Fit
) -> list[tuple[FloatArray, NDArray[np.bool_]]]:
    """Other converged minima that fit as well as the best (cost within Δχ² = 9) but
    differ from it by more than 3 standard deviations in some parameters: a discrete
    ambiguity that the local (Jacobian) uncertainty cannot show."""
    cov, _, _, s2 = _covariance(prob.jacobian(best.theta), prob.residual(best.theta))
    std = np.sqrt(np.maximum(np.diag(cov), 0.0))
    out = []
    for fit in fits:
        if fit is best or fit.status <= 0 or 2.0 * (fit.cost - best.cost) > 9.0 * s2:
            continue
        differs = np.abs(fit.theta - best.theta) > 3.0 * std
        if np.any(differs) and not any(np.allclose(fit.theta, t, atol=1e-3) for t, _ in out):
            out.append((fit.theta, differs))
    return out


def _note_alternatives(
    result: IdentificationResult,
    prob: _Problem,
    alternatives: Sequence[tuple[FloatArray, NDArray[np.bool_]]],
) -> None:
    names = _param_names(prob.n)
    poor = list(result.poorly_determined)
    for theta, differs in alternatives:
        p = prob.full(theta)
        changed = [names[prob.free[i]] for i in np.flatnonzero(differs)]
        values = ", ".join(f"{k} = {p[names.index(k)]:.4g}" for k in changed)
        result.notes.append(
            "another parameter set fits the data as well (a second minimum, not a local "
            f"uncertainty): {values}; these parameters are not determined by this FRF"
        )
        poor += [k for k in changed if k not in poor]
    result.poorly_determined = tuple(k for k in names if k in poor)


def _mode_std(
    prob: _Problem, theta: FloatArray, cov: FloatArray, n_modes: int
) -> tuple[FloatArray, FloatArray]:
    """Standard uncertainty of the modal frequencies and damping ratios (delta method)."""
    nan = np.full(n_modes, np.nan)
    if not np.all(np.isfinite(cov)):
        finite = np.isfinite(np.diag(cov))
    else:
        finite = np.ones(theta.size, dtype=bool)
    jf = np.zeros((n_modes, theta.size))
    jz = np.zeros((n_modes, theta.size))
    step = 1e-6
    for i in range(theta.size):
        d = np.zeros(theta.size)
        d[i] = step
        fp, zp, _ = _modes(prob.full(theta + d), prob.n)
        fm, zm, _ = _modes(prob.full(theta - d), prob.n)
        if fp.size != n_modes or fm.size != n_modes:
            return nan, nan.copy()
        jf[:, i] = (fp - fm) / (2 * step)
        jz[:, i] = (zp - zm) / (2 * step)
    sub = cov[np.ix_(finite, finite)]
    with np.errstate(invalid="ignore"):
        vf = np.einsum("mi,ij,mj->m", jf[:, finite], sub, jf[:, finite])
        vz = np.einsum("mi,ij,mj->m", jz[:, finite], sub, jz[:, finite])
    # A parameter that the data do not determine but that moves a mode: unknown.
    for i in np.flatnonzero(~finite):
        vf = np.where(np.abs(jf[:, i]) > 1e-9, np.inf, vf)
        vz = np.where(np.abs(jz[:, i]) > 1e-9, np.inf, vz)
    return np.sqrt(np.maximum(vf, 0.0)), np.sqrt(np.maximum(vz, 0.0))


class _TimeProblem:
    """The response to the measured excitation, simulated from rest, against the
    measured one: ``y = IFFT(H(iω) · FFT(x))`` on a zero-padded grid, i.e. the
    excitation taken as band-limited (as an acquisition with anti-alias filters
    records it) and zero before the record; exact Jacobian from dH/dθ."""

    def __init__(self, prob: _Problem, x: FloatArray, y: FloatArray, fs: float, theta0: Any):
        from scipy import fft

        self.prob = prob
        self.size = x.size
        lam = np.linalg.eigvals(_state_matrix(prob.full(theta0), prob.n))
        decay = 1.0 / max(float(np.min(-lam.real)), 1e-3)
        pad = int(min(max(20.0 * decay, 2.0) * fs, 2 * x.size))
        self.nfft = fft.next_fast_len(x.size + pad, real=True)
        self.spectrum = fft.rfft(x, self.nfft)
        self.omega = 2 * np.pi * fft.rfftfreq(self.nfft, 1.0 / fs)
        self.y = y
        self.rms = float(np.sqrt(np.mean(y**2)))
        if self.rms == 0:
            raise DataError("the response is identically zero", "response")

    def _frf(self, theta: FloatArray, jacobian: bool) -> tuple[Any, Any]:
        prob = self.prob
        p = prob.full(theta)
        return _frf(p, prob.n, self.omega, prob.inp, prob.out, prob.kind, jacobian)

    def residual(self, theta: FloatArray) -> FloatArray:
        from scipy import fft

        h, _ = self._frf(theta, False)
        sim = fft.irfft(h * self.spectrum, self.nfft)[: self.size]
        return (sim - self.y) / self.rms

    def jacobian(self, theta: FloatArray) -> FloatArray:
        from scipy import fft

        _, dh = self._frf(theta, True)
        p = self.prob.full(theta)
        dtheta = dh[:, self.prob.free] * p[self.prob.free]
        sims = fft.irfft(dtheta * self.spectrum[:, None], self.nfft, axis=0)[: self.size]
        return sims / self.rms


def _refine_in_time(
    result: IdentificationResult,
    prob: _Problem,
    best: _Fit,
    center: FloatArray,
    series: tuple[FloatArray, FloatArray, FloatArray, float],
    max_nfev: int,
    poor_threshold: float,
) -> None:
    """Least squares on the simulated response to the measured excitation, from rest,
    starting from the FRF fit; updates ``result`` in place."""
    _, x, y, fs = series
    tp = _TimeProblem(prob, x, y, fs, best.theta)
    lower, upper = center - _LOG_BOUND, center + _LOG_BOUND
    sol = _trf_fit(tp, np.clip(best.theta, lower + 1e-9, upper - 1e-9), lower, upper, max_nfev)
    theta = sol.x
    r = tp.residual(theta)
    cov, sv, _, _ = _covariance(tp.jacobian(theta), r, split=False)
    rel = np.sqrt(np.maximum(np.diag(cov), 0.0))
    p = prob.full(theta)
    names = _param_names(prob.n)
    poor = []
    at_bound = np.abs(np.abs(theta - center) - _LOG_BOUND) < 1e-3
    for i, j in enumerate(prob.free):
        value = float(rel[i]) if np.isfinite(rel[i]) else math.inf
        result.parameters[names[j]] = float(p[j])
        result.relative_std[names[j]] = value
        result.std[names[j]] = value * float(p[j]) if math.isfinite(value) else math.inf
        if not value <= poor_threshold or at_bound[i]:
            poor.append(names[j])
    result.poorly_determined = tuple(poor)
    result.covariance = cov
    result.singular_values = sv
    result.condition_number = float(sv[0] / sv[-1]) if sv[-1] > 0 else math.inf
    result.time_rms_relative_error = float(np.sqrt(np.mean(r**2)))
    result.fitted = prob.model(theta)
    err = np.abs(result.fitted - prob.measured) / prob.scale
    result.rms_relative_error = float(
        np.sqrt(np.sum(prob.weights**2 * err**2) / np.sum(prob.weights**2))
    )
    fn, zeta, real = _modes(p, prob.n)
    result.natural_frequencies_hz, result.damping_ratios, result.real_poles = fn, zeta, real
    result.natural_frequencies_std, result.damping_ratios_std = _mode_std(prob, theta, cov, fn.size)
    result.nfev += int(sol.nfev)
    result.converged = result.converged and sol.status > 0
    result.message = str(sol.message)
    result.notes.append(
        "refined in the time domain: the response to the measured excitation simulated "
        "from rest (the excitation taken as band-limited and zero before the record); "
        "the uncertainties assume white sensor noise on the response"
    )


def _finish(result: IdentificationResult, max_rms_error: float, allow_poor_fit: bool) -> None:
    """Raise :class:`FitError` for an unconverged or poor fit (or flag it in ``notes``)."""
    problems = []
    if not result.converged:
        hint = "raise max_nfev or give a better initial model"
        if result.poorly_determined:
            hint += (
                f"; the data leave {', '.join(result.poorly_determined)} poorly determined, "
                "so the fit wanders along them: fix some of them at known values or measure "
                "a response that depends on them"
            )
        problems.append(
            f"the least-squares fit did not converge ({result.message}; {result.nfev} "
            f"evaluations): {hint}"
        )
    if not result.rms_relative_error <= max_rms_error:
        problems.append(
            f"the fit is poor: RMS relative error {100 * result.rms_relative_error:.1f} % > "
            f"max_rms_error = {100 * max_rms_error:g} %; the {result.n_masses}-mass chain "
            "does not reproduce the data (wrong model, input/output/kind, units or phase "
            "convention, or too much noise)"
        )
    if not problems:
        return
    if allow_poor_fit:
        result.notes.extend(f"WARNING: {p}" for p in problems)
        return
    name = "max_nfev" if not result.converged else "max_rms_error"
    message = "; ".join(problems) + " (allow_poor_fit=True returns it anyway)"
    raise FitError(message, name, result)
