"""Pantograph identification from a (simulated) excitation experiment.

The references are the exact frequency response and eigenvalues of the chain model (with
the paper's Table 2 pantograph as the simulated truth), the transfer functions of the
compiled core, and the parameters of the simulated tests; each test states its tolerance.
Only the tests that run the core are marked ``core``.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import pantors
from pantors import identify
from pantors.cli import main
from pantors.errors import PantorsError
from pantors.identify import DataError, FitError, IdentificationError, ModelError

# Table 2 of Abdullah et al. (2013): strip, head, frame.
TABLE2 = {
    "masses": [12.0, 5.0, 10.38],
    "stiffnesses": [32992.0, 14544.0, 611.85],
    "dampings": [12.31, 0.11, 50.92],
}
TABLE2_VECTOR = np.array(TABLE2["masses"] + TABLE2["stiffnesses"] + TABLE2["dampings"])
NAMES3 = ["m1", "m2", "m3", "k1", "k2", "k3", "c1", "c2", "c3"]
# A start away from the truth (factors 0.5-2.5 on every parameter), so that the fit
# does not begin at the answer (the default start for 3 masses *is* Table 2).
FAR_START = {
    "masses": [8.0, 8.0, 15.0],
    "stiffnesses": [20000.0, 25000.0, 1000.0],
    "dampings": [25.0, 1.0, 30.0],
}
# A two-mass pantograph unlike the default two-mass start (EN 50318 reference values).
TWO_MASS = {"masses": [9.0, 12.0], "stiffnesses": [6000.0, 300.0], "dampings": [20.0, 60.0]}


def _errors(result: identify.IdentificationResult, truth: np.ndarray) -> dict[str, float]:
    return {
        name: abs(result.parameters[name] / truth[i] - 1.0)
        for i, name in enumerate(result.parameters)
    }


@pytest.fixture(scope="module")
def shaker_test() -> identify.Experiment:
    # Random force on the contact strip, accelerometer on the strip (force transducer
    # and accelerometer on the head: the usual shaker set-up), 2 % sensor noise.
    return identify.excitation_experiment(
        TABLE2, "random", kind="accelerance", noise=0.02, duration=300.0, seed=1
    )


@pytest.fixture(scope="module")
def shaker_fit(shaker_test: identify.Experiment) -> identify.IdentificationResult:
    return shaker_test.fit(initial=FAR_START)


@pytest.fixture(scope="module")
def receptance_test() -> identify.Experiment:
    return identify.excitation_experiment(TABLE2, "random", noise=0.02, seed=1)


# --------------------------------------------------------------------------------------
# The model
# --------------------------------------------------------------------------------------


def test_modes_of_table2() -> None:
    # Reference: the poles of Table 2 in docs/transfer_functions.md (0.7461, 6.7622,
    # 17.3500 Hz; zeta 0.1912, 0.0370, 0.0160), printed to 4 digits: tolerance 1e-4.
    modes = identify.chain_modes(TABLE2)
    assert modes["frequencies_hz"] == pytest.approx([0.7461, 6.7622, 17.3500], abs=1e-4)
    assert modes["damping_ratios"] == pytest.approx([0.1912, 0.0370, 0.0160], abs=1e-4)
    assert modes["real_poles"].size == 0


def test_frf_jacobian_matches_finite_differences() -> None:
    # The analytic dH/dln(p) (adjoint of Z = K - w^2 M + iwC) against central differences
    # with a step of 1e-6 in ln(p): tolerance 1e-7 of max |H| (the differences carry
    # ~1e-10 of round-off and ~1e-12 of truncation).
    p = TABLE2_VECTOR
    omega = 2 * np.pi * np.logspace(-1, 1.6, 40)
    for inp in identify.INPUTS:
        for kind in identify.KINDS:
            for out in range(3):
                h, dh = identify.model._frf(p, 3, omega, inp, out, kind, jacobian=True)
                assert dh is not None
                for j in range(p.size):
                    up, down = p.copy(), p.copy()
                    up[j] *= math.exp(1e-6)
                    down[j] *= math.exp(-1e-6)
                    hp, _ = identify.model._frf(up, 3, omega, inp, out, kind)
                    hm, _ = identify.model._frf(down, 3, omega, inp, out, kind)
                    fd = (hp - hm) / 2e-6
                    err = np.max(np.abs(fd - p[j] * dh[:, j]))
                    assert err <= 1e-7 * np.max(np.abs(h)), (inp, kind, out, j)


@pytest.mark.core
def test_frf_matches_the_core_transfer_functions() -> None:
    # Reference: G1 = Y_strip/Y_body and G2 = Y_strip/F_frame of the compiled core
    # (crates/panto/src/transfer.rs), evaluated at s = i*2*pi*f: tolerance 1e-9 relative.
    tf = pantors.transfer_functions(TABLE2)
    f = np.logspace(-1, 1.7, 30)
    s = 2j * np.pi * f
    g1 = np.polyval(tf["g1"]["num"], s) / np.polyval(tf["g1"]["den"], s)
    g2 = np.polyval(tf["g2"]["num"], s) / np.polyval(tf["g2"]["den"], s)
    base = identify.chain_frf(TABLE2, f, input="base", output="strip")
    frame = identify.chain_frf(TABLE2, f, input="force_frame", output="strip")
    assert np.max(np.abs(base / g1 - 1)) < 1e-9
    assert np.max(np.abs(frame / g2 - 1)) < 1e-9


def test_experiment_frf_matches_the_exact_frf() -> None:
    # A noise-free simulated test (time domain, exact first-order-hold discretisation)
    # against the exact FRF: the H1 estimate scatters by its leakage error only, median
    # 0.5 % and at most 6 % near the lightly damped resonances.
    exp = identify.excitation_experiment(TABLE2, "random", noise=0.0, seed=3)
    rel = np.abs(exp.frf / exp.true_frf - 1)
    assert np.median(rel) < 0.005
    assert rel.max() < 0.06
    assert exp.frequencies[0] >= 0.2 and exp.frequencies[-1] <= 30.0
    assert exp.time.size == exp.excitation.size == exp.response.size == 60000


def test_experiment_noise_level() -> None:
    # Sensor noise of 2 % of the response RMS: the difference between a noisy and a
    # noise-free record of the same seed has that RMS (tolerance 2 % of it).
    clean = identify.excitation_experiment(TABLE2, "sine_sweep", noise=0.0, duration=60, seed=5)
    noisy = identify.excitation_experiment(TABLE2, "sine_sweep", noise=0.02, duration=60, seed=5)
    ratio = np.std(noisy.response - clean.response) / np.std(clean.response)
    assert ratio == pytest.approx(0.02, rel=0.02)
    np.testing.assert_array_equal(noisy.excitation, clean.excitation)


# --------------------------------------------------------------------------------------
# Recovery
# --------------------------------------------------------------------------------------


def test_shaker_test_of_table2_recovers_the_parameters(
    shaker_fit: identify.IdentificationResult,
) -> None:
    # Acceptance: simulated test of Table 2 with 2 % noise, fitted from a start 0.5-2.5x
    # off. Every parameter that the response determines is recovered within 5 %; the
    # head-frame damper c2 = 0.11 N s/m (a 2e-4 share of the modal damping) is the one
    # flagged as poorly determined.
    result = shaker_fit
    errors = _errors(result, TABLE2_VECTOR)
    assert result.poorly_determined == ("c2",)
    for name in result.well_determined:
        assert errors[name] < 0.05, (name, errors[name])
    assert set(result.well_determined) == set(NAMES3) - {"c2"}
    assert result.relative_std["c2"] > result.poor_threshold
    assert result.converged and result.rms_relative_error < 0.03
    # The fitted modes agree with the truth's (reference: chain eigenvalues) within 0.5 %.
    truth = identify.chain_modes(TABLE2)
    np.testing.assert_allclose(result.natural_frequencies_hz, truth["frequencies_hz"], 5e-3)
    np.testing.assert_allclose(result.damping_ratios, truth["damping_ratios"], 2e-2)


def test_uncertainties_are_consistent_with_the_errors(
    shaker_fit: identify.IdentificationResult,
) -> None:
    # The reported standard uncertainties (s^2 (J^T J)^-1, inflated for correlated
    # residuals) explain the actual errors: each within 4 standard deviations.
    result = shaker_fit
    for i, name in enumerate(NAMES3):
        if name in result.poorly_determined:
            continue
        error = abs(math.log(result.parameters[name] / TABLE2_VECTOR[i]))
        assert error < 4 * result.relative_std[name], name
        assert result.std[name] == pytest.approx(
            result.relative_std[name] * result.parameters[name]
        )
    assert np.all(np.isfinite(result.natural_frequencies_std))


def test_receptance_test_recovers_masses_and_stiffnesses(
    receptance_test: identify.Experiment,
) -> None:
    # Displacement (receptance) test of Table 2, 2 % noise: the sensor noise swamps the
    # small high-frequency response, so the dampers are less well determined, but every
    # mass and stiffness is within 5 % and c2 is flagged.
    result = receptance_test.fit(initial=FAR_START)
    errors = _errors(result, TABLE2_VECTOR)
    for name in ("m1", "m2", "m3", "k1", "k2", "k3"):
        assert errors[name] < 0.05, (name, errors[name])
    assert "c2" in result.poorly_determined
    for name in result.well_determined:
        assert errors[name] < 4 * result.relative_std[name] + 1e-3, name


def test_two_mass_pantograph_from_the_default_start() -> None:
    # A two-mass pantograph (not the default start) from a receptance test with 2 %
    # noise: every parameter within 5 %, none poorly determined.
    exp = identify.excitation_experiment(TWO_MASS, "random", seed=2, f_range=(0.2, 30.0))
    result = exp.fit()
    truth = np.array(TWO_MASS["masses"] + TWO_MASS["stiffnesses"] + TWO_MASS["dampings"])
    errors = _errors(result, truth)
    assert result.n_masses == 2 and result.poorly_determined == ()
    assert max(errors.values()) < 0.05, errors
    assert len(result.natural_frequencies_hz) == 2


def test_exact_frf_gives_an_exact_fit() -> None:
    # Noise-free exact FRF of Table 2 (200 frequencies, 0.1-40 Hz): recovered to 1e-6,
    # RMS relative error below 1e-8.
    f = np.logspace(-1, np.log10(40), 200)
    h = identify.chain_frf(TABLE2, f)
    result = identify.fit_pantograph(f, h, initial=FAR_START)
    np.testing.assert_allclose(result.vector, TABLE2_VECTOR, rtol=1e-6)
    assert result.rms_relative_error < 1e-8


def test_time_series_path(shaker_test: identify.Experiment) -> None:
    # The raw time series (H1 estimate inside fit_pantograph, coherence-weighted) and the
    # time-domain refinement: the determined parameters within 5 % either way.
    exp = shaker_test
    series = {"time": exp.time, "excitation": exp.excitation, "response": exp.response}
    for method in ("frf", "time"):
        result = identify.fit_pantograph(
            **series, kind="accelerance", method=method, initial=FAR_START
        )
        errors = _errors(result, TABLE2_VECTOR)
        assert "c2" in result.poorly_determined
        for name in result.well_determined:
            assert errors[name] < 0.05, (method, name, errors[name])
        assert result.coherence is not None
    # the time-domain residual is the sensor noise: 2 % of the response RMS (+-10 %)
    assert result.time_rms_relative_error == pytest.approx(0.02, rel=0.1)


def test_sine_sweep_and_fixed_parameters() -> None:
    # A logarithmic sine sweep, slow enough for the 17.35 Hz mode (zeta 0.016) by
    # ISO 7626-2, with c2 held at its true value: the other eight within 5 %.
    exp = identify.excitation_experiment(
        TABLE2, "sine_sweep", kind="accelerance", duration=900.0, sample_rate=100.0, seed=4
    )
    result = exp.fit(initial=FAR_START, fixed={"c2": 0.11})
    assert result.fixed == ("c2",) and result.parameters["c2"] == 0.11
    assert result.std["c2"] == 0.0
    errors = _errors(result, TABLE2_VECTOR)
    assert max(errors.values()) < 0.05, errors


def test_base_excitation_fixes_the_scale_with_a_known_parameter() -> None:
    # Roof (base) excitation, head response: the transmissibility is a ratio, so the
    # frame mass is given (10.38 kg); the rest is recovered within 5 % (c2 aside).
    exp = identify.excitation_experiment(
        TABLE2, "random", input_point="base", output="head", seed=6
    )
    result = exp.fit(initial=FAR_START, fixed={"m3": 10.38})
    errors = _errors(result, TABLE2_VECTOR)
    for name in result.well_determined:
        assert errors[name] < 0.05, (name, errors[name])
    assert any("scale" in note for note in result.notes)


def test_result_is_a_pantograph_section(
    shaker_fit: identify.IdentificationResult, tmp_path: Path
) -> None:
    # Reference: the [pantograph] schema of pantors.config (resolve_config validates it);
    # tolerance: the section round-trips through overrides and TOML to 1e-12.
    section = shaker_fit.pantograph
    assert section["masses"] == shaker_fit.masses and section["static_force"] == 54.0
    resolved = pantors.resolve_config(overrides={"pantograph": section})
    assert resolved["pantograph"]["stiffnesses"] == pytest.approx(shaker_fit.stiffnesses)
    resolved = pantors.resolve_config(overrides=shaker_fit.overrides())
    assert resolved["pantograph"]["dampings"] == pytest.approx(shaker_fit.dampings)
    path = shaker_fit.to_toml(tmp_path / "fitted.toml")
    loaded = pantors.resolve_config(path)
    assert loaded["pantograph"]["masses"] == pytest.approx(shaker_fit.masses, rel=1e-12)
    text = shaker_fit.summary()
    assert "poorly determined" in text and "c2" in text and "Hz" in text


@pytest.mark.core
def test_fitted_section_runs_in_run_case(shaker_fit: identify.IdentificationResult) -> None:
    # A short run (5 m at 300 km/h) with the fitted pantograph, as a section and as
    # dotted overrides.
    result = pantors.run_case(300, overrides={"pantograph": shaker_fit.pantograph, "x_end": 5.0})
    assert result.params["pantograph"]["masses"] == pytest.approx(shaker_fit.masses)
    assert np.all(np.isfinite(result.contact_force))
    result = pantors.run_case(300, overrides={**shaker_fit.overrides(), "x_end": 5.0})
    assert result.pantograph_displacement.shape[1] == 3


def test_plot_is_written(shaker_fit: identify.IdentificationResult, tmp_path: Path) -> None:
    # Reference: the plot's layout (magnitude, phase, coherence); a PNG of > 10 kB.
    path = tmp_path / "fit.png"
    fig = shaker_fit.plot(path)
    assert path.stat().st_size > 10_000
    assert len(fig.axes) == 3  # magnitude, phase, coherence


# --------------------------------------------------------------------------------------
# Bad data and models that cannot be fitted: clear errors
# --------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def frf() -> tuple[np.ndarray, np.ndarray]:
    f = np.logspace(-1, np.log10(30), 60)
    return f, identify.chain_frf(TABLE2, f)


def test_errors_are_value_errors() -> None:
    # Reference: the issue (bad data give ValueError subclasses); exact class checks.
    for cls in (IdentificationError, DataError, ModelError, FitError):
        assert issubclass(cls, ValueError) and issubclass(cls, PantorsError)


def test_nan_in_the_frf(frf: tuple[np.ndarray, np.ndarray]) -> None:
    # Bad data below: each raises its documented error class, and the message names the
    # argument (and the offending index or value) - exact type and pattern match.
    f, h = frf
    bad = h.copy()
    bad[7] = np.nan
    with pytest.raises(DataError, match=r"frf contains 1 non-finite.*index 7") as info:
        identify.fit_pantograph(f, bad)
    assert info.value.name == "frf"


def test_inf_in_the_frequencies(frf: tuple[np.ndarray, np.ndarray]) -> None:
    # inf in the frequencies: DataError naming 'frequencies'.
    f, h = frf
    bad = f.copy()
    bad[3] = np.inf
    with pytest.raises(DataError, match="frequencies contains") as info:
        identify.fit_pantograph(bad, h)
    assert info.value.name == "frequencies"


def test_nan_in_a_time_series(shaker_test: identify.Experiment) -> None:
    # NaN in a time series: DataError naming 'response'.
    response = shaker_test.response.copy()
    response[100] = np.nan
    with pytest.raises(DataError, match="response contains") as info:
        identify.fit_pantograph(
            time=shaker_test.time, excitation=shaker_test.excitation, response=response
        )
    assert info.value.name == "response"


def test_too_few_frequencies(frf: tuple[np.ndarray, np.ndarray]) -> None:
    # 6 frequencies, fewer than the floor of 8 and than the 9 free parameters.
    f, h = frf
    with pytest.raises(DataError, match="needs at least 9"):
        identify.fit_pantograph(f[::10][:6], h[::10][:6])


def test_fewer_frequencies_than_free_parameters(frf: tuple[np.ndarray, np.ndarray]) -> None:
    # 8 frequencies is the floor, but 9 free parameters need 9.
    f, h = frf
    with pytest.raises(DataError, match=r"8 frequencies .* 9 free parameters needs at least 9"):
        identify.fit_pantograph(f[::7][:8], h[::7][:8])


def test_frequencies_not_increasing(frf: tuple[np.ndarray, np.ndarray]) -> None:
    # Two frequencies swapped: the message names the first out-of-order index.
    f, h = frf
    bad = f.copy()
    bad[[10, 11]] = bad[[11, 10]]
    with pytest.raises(DataError, match=r"strictly increasing: frequencies\[10\]"):
        identify.fit_pantograph(bad, h)


def test_repeated_frequency(frf: tuple[np.ndarray, np.ndarray]) -> None:
    # A repeated frequency is not strictly increasing either.
    f, h = frf
    bad = f.copy()
    bad[5] = bad[4]
    with pytest.raises(DataError, match="strictly increasing"):
        identify.fit_pantograph(bad, h)


def test_mismatched_lengths(frf: tuple[np.ndarray, np.ndarray]) -> None:
    # frf one value short of the frequencies.
    f, h = frf
    with pytest.raises(DataError, match="frf has 59 values but frequencies has 60"):
        identify.fit_pantograph(f, h[:-1])


def test_mismatched_time_series(shaker_test: identify.Experiment) -> None:
    # excitation 5 samples short of time and response.
    with pytest.raises(DataError, match="mismatched lengths"):
        identify.fit_pantograph(
            time=shaker_test.time,
            excitation=shaker_test.excitation[:-5],
            response=shaker_test.response,
        )


def test_non_uniform_time(shaker_test: identify.Experiment) -> None:
    # A 1 ms jump in the time axis (0.2 of a step at 200 Hz): not uniformly sampled.
    time = shaker_test.time.copy()
    time[500:] += 0.001
    with pytest.raises(DataError, match="uniformly sampled"):
        identify.fit_pantograph(
            time=time, excitation=shaker_test.excitation, response=shaker_test.response
        )


def test_real_valued_frf(frf: tuple[np.ndarray, np.ndarray]) -> None:
    # |H| alone has no phase: rejected rather than fitted as a real FRF.
    f, h = frf
    with pytest.raises(DataError, match="must be complex"):
        identify.fit_pantograph(f, np.abs(h))


def test_wrong_phase_convention(frf: tuple[np.ndarray, np.ndarray]) -> None:
    # exp(-iwt) data (the conjugate) at a driving point are not passive in pantors' sign.
    f, h = frf
    with pytest.raises(DataError, match="exp\\(-iωt\\) convention"):
        identify.fit_pantograph(f, np.conj(h))


def test_accelerance_without_its_kind_hints_at_the_kind(
    frf: tuple[np.ndarray, np.ndarray],
) -> None:
    # Reference: A = -ω² H (exact model data). Passed as a receptance (the default kind),
    # the error names the kind to pass, not the exp(-iωt) convention; and vice versa.
    f, h = frf
    accelerance = -((2 * np.pi * f) ** 2) * h
    with pytest.raises(DataError, match="looks like an accelerance") as info:
        identify.fit_pantograph(f, accelerance)
    assert "kind='accelerance'" in str(info.value) and "exp(-iωt)" not in str(info.value)
    with pytest.raises(DataError, match="looks like a receptance") as info:
        identify.fit_pantograph(f, h, kind="accelerance")
    assert "kind='receptance'" in str(info.value)
    # The conjugate of an accelerance is the convention, not the kind.
    with pytest.raises(DataError, match="exp\\(-iωt\\) convention"):
        identify.fit_pantograph(f, np.conj(accelerance), kind="accelerance")


def test_cli_identify_accelerance_without_kind_hints_at_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], frf: tuple[np.ndarray, np.ndarray]
) -> None:
    # The same exact accelerance as a CSV, without --kind: exit status 2, and the message
    # says --kind accelerance.
    f, h = frf
    a = -((2 * np.pi * f) ** 2) * h
    path = tmp_path / "accelerance.csv"
    rows = "".join(f"{x:.17g},{y.real:.17g},{y.imag:.17g}\n" for x, y in zip(f, a, strict=True))
    path.write_text("frequency_hz,re,im\n" + rows, encoding="utf-8")
    assert main(["identify", str(path)]) == 2
    err = capsys.readouterr().err
    assert "--kind accelerance" in err and "exp(-iωt)" not in err


def test_everything_fixed(frf: tuple[np.ndarray, np.ndarray]) -> None:
    # All nine parameters fixed: nothing to fit, ModelError naming 'fixed'.
    f, h = frf
    with pytest.raises(ModelError, match="nothing to fit") as info:
        identify.fit_pantograph(f, h, fixed=NAMES3)
    assert info.value.name == "fixed"


@pytest.mark.parametrize("n", [0, 7, 2.5])
def test_n_masses_out_of_range(frf: tuple[np.ndarray, np.ndarray], n: float) -> None:
    # The chain has 1 to 6 masses (the core's MAX_MASSES); 2.5 is not an integer.
    f, h = frf
    with pytest.raises(ModelError, match="1 to 6 masses"):
        identify.fit_pantograph(f, h, n_masses=n)  # type: ignore[arg-type]


def test_unknown_parameter_name(frf: tuple[np.ndarray, np.ndarray]) -> None:
    # A 3-mass chain has k1..k3, not k4.
    f, h = frf
    with pytest.raises(ModelError, match="unknown parameter 'k4'"):
        identify.fit_pantograph(f, h, fixed={"k4": 1.0})


def test_unknown_input_output_and_kind(frf: tuple[np.ndarray, np.ndarray]) -> None:
    # Each unknown name is a ModelError listing the valid ones.
    f, h = frf
    with pytest.raises(ModelError, match="input = 'shaker'"):
        identify.fit_pantograph(f, h, input="shaker")
    with pytest.raises(ModelError, match="output = 'roof'"):
        identify.fit_pantograph(f, h, output="roof")
    with pytest.raises(ModelError, match="kind = 'mobility'"):
        identify.fit_pantograph(f, h, kind="mobility")
    with pytest.raises(ModelError, match="'head' needs a chain of 3"):
        identify.fit_pantograph(f, h, n_masses=2, output="head")


def test_base_excitation_without_a_fixed_parameter() -> None:
    # A transmissibility is unchanged when m, k and c are all scaled together.
    f = np.logspace(-1, np.log10(30), 60)
    h = identify.chain_frf(TABLE2, f, input="base", output="head")
    with pytest.raises(ModelError, match="scale is not identifiable"):
        identify.fit_pantograph(f, h, input="base", output="head")


def test_wrong_model_is_a_poor_fit_not_a_silent_one(shaker_test: identify.Experiment) -> None:
    # A two-mass chain cannot reproduce the three modes of Table 2: FitError, with the
    # result attached; allow_poor_fit=True returns it, flagged.
    with pytest.raises(FitError, match="the fit is poor: RMS relative error") as info:
        shaker_test.fit(n_masses=2)
    assert info.value.result is not None and info.value.result.rms_relative_error > 0.25
    result = shaker_test.fit(n_masses=2, allow_poor_fit=True)
    assert any(note.startswith("WARNING: the fit is poor") for note in result.notes)


def test_fit_that_does_not_converge(frf: tuple[np.ndarray, np.ndarray]) -> None:
    # Two evaluations from a far start cannot converge: FitError naming 'max_nfev'.
    f, h = frf
    with pytest.raises(FitError, match="did not converge") as info:
        identify.fit_pantograph(f, h, initial=FAR_START, max_nfev=2, n_starts=1)
    assert info.value.name == "max_nfev"


def test_too_fast_sweep_warns() -> None:
    # 60 s across 0.16-37.5 Hz passes the 17.35 Hz mode at ~6 times the ISO 7626-2 rate.
    with pytest.warns(pantors.PantorsWarning, match=r"17.3 Hz mode .* ISO 7626-2"):
        identify.excitation_experiment(TABLE2, "sine_sweep", duration=60.0)


def test_bad_experiment_arguments() -> None:
    # f_range above Nyquist, an unknown signal, a NaN noise level.
    with pytest.raises(DataError, match="f_range"):
        identify.excitation_experiment(TABLE2, f_range=(1.0, 150.0), sample_rate=200.0)
    with pytest.raises(ModelError, match="excitation = 'chirp'"):
        identify.excitation_experiment(TABLE2, "chirp")
    with pytest.raises(DataError, match="noise"):
        identify.excitation_experiment(TABLE2, noise=float("nan"))


# --------------------------------------------------------------------------------------
# Command line
# --------------------------------------------------------------------------------------


def test_cli_identify_frf_csv(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], shaker_test: identify.Experiment
) -> None:
    # Reference: the Table 2 truth of the record; masses within 5 % from the written TOML,
    # the plot written (> 10 kB), exit status 0.
    data = shaker_test.to_csv(tmp_path / "frf.csv", which="frf")
    plot, toml = tmp_path / "fit.png", tmp_path / "out.toml"
    argv = ["identify", str(data), "--model", "3mass", "--kind", "accelerance"]
    assert main([*argv, "--plot", str(plot), "--toml", str(toml)]) == 0
    out = capsys.readouterr().out
    assert "poorly determined" in out and "m1 (kg)" in out
    assert plot.stat().st_size > 10_000
    fitted = pantors.resolve_config(toml)["pantograph"]
    np.testing.assert_allclose(fitted["masses"], TABLE2["masses"], rtol=0.05)


def test_cli_identify_time_series_csv(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # A small record (60 s at 100 Hz) of the two-mass pantograph, fitted from the time
    # series: exit status 0 and a two-mass [pantograph] section in the TOML.
    exp = identify.excitation_experiment(
        TWO_MASS, "random", duration=60.0, sample_rate=100.0, f_range=(0.5, 20.0), seed=3
    )
    data = exp.to_csv(tmp_path / "record.csv")
    toml = tmp_path / "two.toml"
    assert main(["identify", str(data), "--model", "2mass", "--toml", str(toml)]) == 0
    assert "2 masses" in capsys.readouterr().out
    fitted = pantors.resolve_config(toml)["pantograph"]
    assert len(fitted["masses"]) == 2


def test_cli_identify_bad_csv(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # A non-number, a header with neither layout, an unknown model: exit status 2.
    path = tmp_path / "bad.csv"
    path.write_text("frequency_hz,re,im\n1.0,2.0,x\n", encoding="utf-8")
    assert main(["identify", str(path)]) == 2
    assert "column 'im'" in capsys.readouterr().err
    path.write_text("a,b\n1,2\n", encoding="utf-8")
    assert main(["identify", str(path)]) == 2
    assert main(["identify", str(path), "--model", "9mass"]) == 2


def test_cli_identify_poor_fit_exits_1(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], shaker_test: identify.Experiment
) -> None:
    # A two-mass model of the three-mass record: the fit fails, exit status 1.
    data = shaker_test.to_csv(tmp_path / "frf.csv", which="frf")
    assert main(["identify", str(data), "--model", "2mass", "--kind", "accelerance"]) == 1
    assert "the fit failed" in capsys.readouterr().err
