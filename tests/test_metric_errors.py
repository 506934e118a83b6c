"""The error contract (issue 15) for the metrics, sections, study and validation API.

Every bad input below must raise :class:`pantors.ConfigError` (a ValueError) whose
``name`` is the argument or field at fault, whose ``value`` and ``expected`` are filled
in, and whose message names the field. The reference is the contract itself (the issue's
text and the docstring of :mod:`pantors.errors`); no tolerance applies. No case needs
the compiled core: each input is rejected before any run starts.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import pantors
from pantors import ConfigError, metrics, paper, sections, validation

T = 1e-3 * np.arange(1001)  # 1 s on a 1 ms grid
F = np.full_like(T, 54.0)
SIG = (T, F, 36.0)  # 10 m/s: the run covers 0 to 10 m

# (label, call, the field named in ConfigError.name)
CASES: list[tuple[str, Callable[[], Any], str]] = [
    (
        "zero sample interval",
        lambda: metrics.cost_function(SIG, sample_interval=0.0),
        "sample_interval",
    ),
    (
        "NaN sample interval",
        lambda: metrics.cost_function_phase_spread(SIG, sample_interval=float("nan")),
        "sample_interval",
    ),
    ("2-D force", lambda: metrics.cost_function((T, np.vstack([F, F]), 36.0)), "data.force"),
    (
        "2-D time in a mapping",
        lambda: metrics.statistics({"time": [T, T], "contact_force": F}),
        "data.time",
    ),
    ("mapping without force", lambda: metrics.contact_loss_ratio({"time": T}), "data"),
    ("force shorter than time", lambda: metrics.cost_function((T, F[:-1], 36.0)), "data.force"),
    (
        "position shorter than time",
        lambda: metrics.cost_function((T, F, 36.0, T[:-1])),
        "data.position",
    ),
    ("decreasing time", lambda: metrics.contact_loss_ratio((T[::-1], F)), "data.time"),
    ("single sample", lambda: metrics.statistics((T[:1], F[:1])), "data.time"),
    ("no speed for CF", lambda: metrics.cost_function((T, F)), "data.speed_kmh"),
    (
        "no speed for a section",
        lambda: metrics.contact_loss_ratio((T, F), section=(1.0, 2.0)),
        "data.speed_kmh",
    ),
    ("x_from >= x_to", lambda: metrics.cost_function(SIG, section=(5.0, 1.0)), "section"),
    (
        "infinite section end",
        lambda: metrics.statistics(SIG, section=(0.0, float("inf"))),
        "section",
    ),
    (
        "section outside the run",
        lambda: metrics.cost_function(SIG, section=(100.0, 200.0)),
        "section",
    ),
    ("section as a wrong word", lambda: metrics.cost_function(SIG, section="central"), "section"),
    (
        "section of three numbers",
        lambda: metrics.cost_function(SIG, section=(1.0, 2.0, 3.0)),
        "section",
    ),
    (
        "section shorter than a sample interval",
        lambda: metrics.cost_function(SIG, section=(1.0, 1.1)),
        "section",
    ),
    (
        "decreasing position",
        lambda: metrics.contact_loss_ratio((T, F, None, -T), section=(-5.0, -1.0)),
        "data.position",
    ),
    (
        "standing contact point",
        lambda: metrics.contact_loss_ratio((T, F, 0.0), section=(0.0, 1.0)),
        "data.position",
    ),
    ("zero phases", lambda: metrics.cost_function_phase_spread(SIG, n_phases=0), "n_phases"),
    ("negative low-pass", lambda: metrics.statistics(SIG, lowpass_hz=-5.0), "lowpass_hz"),
    ("low-pass above Nyquist", lambda: metrics.statistics(SIG, lowpass_hz=600.0), "lowpass_hz"),
    ("low-pass of one sample", lambda: metrics.lowpass([0.0], [54.0], 20.0), "time"),
    ("band above Nyquist", lambda: metrics.band_statistics(SIG, bands=[(5.0, 900.0)]), "bands"),
    ("inverted band", lambda: metrics.band_statistics(SIG, bands=[(20.0, 5.0)]), "bands"),
    (
        "PSD of too few samples",
        lambda: metrics.contact_force_psd((T[:10], F[:10], 36.0)),
        "section",
    ),
    ("PSD nperseg of 1", lambda: metrics.contact_force_psd(SIG, nperseg=1), "nperseg"),
    (
        "PSD nperseg beyond the section",
        lambda: metrics.contact_force_psd(SIG, nperseg=5000),
        "nperseg",
    ),
    (
        "summary with a bad interval",
        lambda: metrics.summary(SIG, sample_interval=-1.0),
        "sample_interval",
    ),
    (
        "holder force of the wrong shape",
        lambda: metrics.holder_forces(
            {
                "time": T,
                "contact_force": F,
                "holder_force": np.zeros((3, 2)),
                "holder_positions": [1.0, 2.0],
            }
        ),
        "data.holder_force",
    ),
    ("resolve_section with a number", lambda: sections.resolve_section(SIG, 5.0), "section"),
    (
        "central spans of a rigid track",
        lambda: sections.central_spans({"wire": {"kind": "rigid"}}),
        "wire.kind",
    ),
    (
        "central spans of one span",
        lambda: sections.central_spans(
            {"wire": {"kind": "catenary", "span_length": 60.0, "n_spans": 1}}
        ),
        "wire.n_spans",
    ),
    ("range with high < low", lambda: validation.Range(2.0, 1.0), "high"),
    ("range with a NaN low", lambda: validation.Range(float("nan"), 1.0), "low"),
    ("EN 50318 without a speed", lambda: pantors.validate_en50318(speeds=[]), "speeds"),
]


@pytest.mark.parametrize(("label", "call", "name"), CASES, ids=[c[0] for c in CASES])
def test_bad_input_raises_config_error_naming_the_field(
    label: str, call: Callable[[], Any], name: str
) -> None:
    with pytest.raises(ConfigError) as info:
        call()
    error = info.value
    assert isinstance(error, ValueError)
    assert error.name == name, (label, error.name, str(error))
    assert error.value, (label, str(error))
    assert error.expected, (label, str(error))
    # The message names the field (the last part of a dotted name, as some messages say
    # "time" for data.time) and stays the human-readable text alone.
    assert name.rsplit(".", 1)[-1] in str(error) or name == "data", (label, str(error))
    assert str(error) == error.message


@pytest.mark.parametrize("field", ["speeds", "controls", "inputs"])
def test_run_study_without_speeds_controls_or_inputs(tmp_path: Path, field: str) -> None:
    with pytest.raises(ConfigError) as info:
        paper.run_study(tmp_path / "study", progress=False, **{field: []})
    assert info.value.name == field
    assert info.value.value == "[]"
    assert field in str(info.value)
    assert not (tmp_path / "study").exists()


@pytest.mark.parametrize("workers", [-1, 1.5, True])
def test_run_study_with_bad_workers(tmp_path: Path, workers: Any) -> None:
    # The engine's check of workers, raised by run_study before anything is written.
    with pytest.raises(ConfigError) as info:
        paper.run_study(tmp_path / "study", speeds=[300], progress=False, workers=workers)
    assert info.value.name == "workers"
    assert info.value.value == repr(workers)
    assert ">= 0" in info.value.expected
    assert not (tmp_path / "study").exists()


def test_run_study_with_an_unknown_input(tmp_path: Path) -> None:
    with pytest.raises(ConfigError) as info:
        paper.run_study(tmp_path, speeds=[300], progress=False, inputs=("realistic",))
    assert info.value.name == "inputs"
    assert info.value.value == "'realistic'"
    assert "'default'" in info.value.expected


def test_the_range_is_in_the_expected_text() -> None:
    # The valid range is given in numbers where it depends on the data: the output grid
    # of 1 ms has a Nyquist frequency of 500 Hz; a 1 s section holds 1001 samples.
    with pytest.raises(ConfigError) as info:
        metrics.statistics(SIG, lowpass_hz=600.0)
    assert "500" in info.value.expected
    assert info.value.value == "600.0"
    with pytest.raises(ConfigError) as info:
        metrics.contact_force_psd(SIG, nperseg=5000)
    assert "[2, 1001]" in info.value.expected
    assert info.value.value == "5000"
    with pytest.raises(ConfigError) as info:
        metrics.cost_function(SIG, section=(100.0, 200.0))
    assert "0 to 10 m" in info.value.expected
