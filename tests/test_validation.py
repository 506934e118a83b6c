"""The EN 50318 harness: statistics on synthetic signals, pass/fail, the report, the preset.

The statistics are checked against values known in closed form, so the table cannot be a
tautology of the code that makes it:

* a 2.5 Hz sine plus an offset, sampled on a 1 ms grid, over a section of exactly five
  periods: the discrete mean, standard deviation, maximum and minimum are exact; the 20 Hz
  zero-phase Butterworth filter changes a 2.5 Hz amplitude by |H|^2 - 1 = -(2.5/20)^8,
  about 6e-8 relative, so 1e-5 N is a bound with a wide margin;
* a step filtered by the zero-phase filter: its response is antisymmetric about the step,
  so the mean of a window centred on it is the mid value, and the overshoot above equals
  the undershoot below (to rounding);
* a contact loss on a block of samples, whose trapezoidal time share is exact;
* a support uplift chosen per support and per time, of which only the supports inside the
  section count, and only while the contact point is in it.

Tests that run the compiled core are marked ``core``; they skip only when the core rejects
``wire.kind = "catenary"`` (an extension older than the catenary model), so that they run
as soon as it is built with it.
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
import pytest

import pantors
from pantors import _native, config, validation
from pantors.cli import build_parser, main
from pantors.errors import ConfigError, ConvergenceError, UnknownKeyError
from pantors.result import CaseResult
from pantors.validation import (
    EN50318_RANGES,
    QUANTITIES,
    Range,
    ValidationReport,
    analysis_section,
    compare,
    evaluate,
)

T = TypeVar("T")

DT = 1e-3
SECTION = (100.0, 300.0)  # m; with the contact point at 100 m/s: t = 1 s to 3 s


def grid(duration: float = 4.0) -> np.ndarray:
    return DT * np.arange(round(duration / DT) + 1)


def signal(force: np.ndarray, **extra: Any) -> dict[str, Any]:
    """A mapping as pantors.metrics takes it, the contact point moving at 100 m/s."""
    t = grid(DT * (len(force) - 1))
    return {"time": t, "contact_force": force, "contact_position": 100.0 * t, **extra}


def sine(offset: float = 115.0, amplitude: float = 30.0, hz: float = 2.5) -> dict[str, Any]:
    t = grid()
    return signal(offset + amplitude * np.sin(2 * np.pi * hz * t))


# -- statistics on synthetic signals -------------------------------------------------------


def test_sine_plus_offset_gives_its_known_statistics() -> None:
    # Section 1-3 s: 2001 samples, five whole periods plus the end sample (where sin = 0).
    # Discrete: mean = 115 exactly; sum of sin^2 over the 2001 samples = 1000, so
    # std = 30 * sqrt(1000 / 2001); max = 145 and min = 85 (the peaks fall on the grid).
    m = evaluate(sine(), SECTION)
    std = 30.0 * math.sqrt(1000.0 / 2001.0)
    assert m["mean"] == pytest.approx(115.0, abs=1e-5)
    assert m["std"] == pytest.approx(std, abs=1e-5)
    assert m["stat_max"] == pytest.approx(115.0 + 3 * std, abs=1e-4)
    assert m["stat_min"] == pytest.approx(115.0 - 3 * std, abs=1e-4)
    assert m["max"] == pytest.approx(145.0, abs=1e-5)
    assert m["min"] == pytest.approx(85.0, abs=1e-5)
    assert m["contact_loss"] == 0.0
    assert m["uplift"] is None  # plain arrays without supports


def test_the_filter_removes_content_above_20_hz() -> None:
    # 115 N plus 10 N at 125 Hz (its peaks on the 1 ms grid): the zero-phase 4th-order
    # Butterworth at 20 Hz passes |H(125 Hz)|^2 = 1 / (1 + 6.25^8) = 4.4e-7 of it, i.e.
    # 4.4 uN of amplitude; unfiltered, the maximum is the peak, 125 N.
    force = 115.0 + 10.0 * np.sin(2 * np.pi * 125.0 * grid())
    m = evaluate(signal(force), SECTION)
    assert m["std"] < 1e-4
    assert m["max"] == pytest.approx(115.0, abs=1e-4)
    raw = evaluate(signal(force), SECTION, lowpass_hz=None)
    assert raw["max"] == pytest.approx(125.0, abs=1e-9)


def test_a_filtered_step_is_antisymmetric_about_the_step() -> None:
    # 100 N before 2 s, 140 N after, 120 N on the step sample: the filtered signal is
    # antisymmetric about (2 s, 120 N), so over 1-3 s its mean is 120 N and its overshoot
    # above 140 N equals its undershoot below 100 N. Unfiltered, max and min are 140/100.
    t = grid()
    force = np.where(t < 2.0, 100.0, 140.0)
    force[np.isclose(t, 2.0)] = 120.0
    m = evaluate(signal(force), SECTION)
    assert m["mean"] == pytest.approx(120.0, abs=1e-9)
    overshoot, undershoot = m["max"] - 140.0, 100.0 - m["min"]
    assert overshoot > 0.5  # the filter rings: the actual max is taken after it
    assert overshoot == pytest.approx(undershoot, abs=1e-9)
    raw = evaluate(signal(force), SECTION, lowpass_hz=None)
    assert (raw["max"], raw["min"]) == (140.0, 100.0)


def test_contact_loss_is_the_time_share_of_zero_force_in_the_section() -> None:
    # Zero force on the 201 samples from 1.5 s to 1.7 s: with trapezoidal weights (dt for
    # each interior sample) that is 0.201 s of the 2 s section: 10.05 %. A loss outside the
    # section (at 0.5 s) does not count.
    t = grid()
    force = np.full_like(t, 115.0)
    force[(t >= 1.5 - 1e-9) & (t <= 1.7 + 1e-9)] = 0.0
    force[(t >= 0.4) & (t <= 0.6)] = 0.0
    m = evaluate(signal(force), SECTION)
    assert m["contact_loss"] == pytest.approx(10.05, rel=1e-12)


def test_uplift_counts_the_supports_in_the_section_while_the_pantograph_is_in_it() -> None:
    # Supports every 60 m; the section 100-300 m holds those at 120, 180, 240 and 300 m.
    # The largest displacement anywhere is 0.2 m at the support at 0 m (outside), and
    # 0.09 m at 180 m but at 3.5 s (after the section); inside, the largest is 0.052 m at
    # 240 m at 2.4 s: the uplift is 52 mm.
    t = grid()
    positions = 60.0 * np.arange(11)
    disp = np.zeros((t.size, positions.size))
    disp[:, 0] = 0.2
    disp[np.isclose(t, 3.5), 3] = 0.09
    disp[np.isclose(t, 2.4), 4] = 0.052
    disp[np.isclose(t, 1.2), 2] = 0.030
    data = signal(np.full_like(t, 115.0), support_displacement=disp, support_positions=positions)
    assert evaluate(data, SECTION)["uplift"] == pytest.approx(52.0, rel=1e-12)


def test_a_caseresult_is_evaluated_like_its_arrays() -> None:
    t = grid()
    data = sine()
    positions = [0.0, 120.0, 240.0]
    disp = np.tile([0.0, 0.01, 0.02], (t.size, 1))
    result = CaseResult(
        {
            **{k: data[k] for k in ("time", "contact_force", "contact_position")},
            "support_displacement": disp,
        },
        {"resolved": {"speed_kmh": 360.0}, "support_positions": positions},
    )
    from_arrays = evaluate(
        {**data, "support_displacement": disp, "support_positions": positions}, SECTION
    )
    assert evaluate(result, SECTION) == from_arrays
    assert from_arrays["uplift"] == pytest.approx(20.0)


# -- ranges and pass/fail ------------------------------------------------------------------


def test_range_ends_are_included_and_non_numbers_fail() -> None:
    r = Range(110.0, 120.0)
    assert r.contains(110.0) and r.contains(120.0) and r.contains(115.0)
    assert not r.contains(math.nextafter(120.0, math.inf))
    assert not r.contains(math.nextafter(110.0, -math.inf))
    assert not r.contains(math.nan) and not r.contains(None) and not r.contains(math.inf)
    zero = Range(0.0, 0.0)
    assert zero.contains(0.0) and zero.contains(-0.0)
    assert not zero.contains(1e-12)


def test_range_text_as_in_the_standards_table() -> None:
    assert Range(110.0, 120.0).text() == "110-120"
    assert Range(-5.0, 20.0).text() == "-5 to 20"
    assert Range(0.0, 0.0).text() == "0"


@pytest.mark.parametrize(("low", "high"), [(2.0, 1.0), (math.nan, 1.0), (0.0, math.inf)])
def test_a_range_needs_finite_ordered_ends(low: float, high: float) -> None:
    with pytest.raises(ValueError, match="finite low <= high"):
        Range(low, high)


def test_ranges_are_the_published_table() -> None:
    # EN 50318:2002 as reproduced by Wang et al. (2016), Table III, and in issue 5.
    table = {
        250.0: [(110, 120), (26, 31), (190, 210), (20, 40), (175, 210), (50, 75), (48, 55), (0, 0)],
        300.0: [(110, 120), (32, 40), (210, 230), (-5, 20), (190, 225), (30, 55), (55, 65), (0, 0)],
    }
    for speed, expected in table.items():
        got = [
            (EN50318_RANGES[speed][q.key].low, EN50318_RANGES[speed][q.key].high)
            for q in QUANTITIES
        ]
        assert got == [(float(a), float(b)) for a, b in expected]


def mid_values(speed: float) -> dict[str, float]:
    return {k: 0.5 * (r.low + r.high) for k, r in EN50318_RANGES[speed].items()}


def test_compare_marks_each_quantity() -> None:
    measured = mid_values(250.0)
    measured["std"] = 31.0  # on the upper edge: passes
    measured["uplift"] = 47.99  # just below: fails
    rows = compare(measured, 250)
    by_key = {row.quantity: row for row in rows}
    assert [row.quantity for row in rows] == [q.key for q in QUANTITIES]
    assert by_key["std"].passed and not by_key["uplift"].passed
    assert sum(not row.passed for row in rows) == 1
    assert (by_key["uplift"].low, by_key["uplift"].high, by_key["uplift"].unit) == (
        48.0,
        55.0,
        "mm",
    )


def test_sine_statistics_against_the_250_kmh_ranges() -> None:
    # The synthetic sine: mean 115 N passes; std 21.2 N fails (26-31 N); mean + 3 sigma
    # 178.6 N fails (190-210 N); mean - 3 sigma 51.4 N fails (20-40 N); max 145 N fails
    # (175-210 N); min 85 N fails (50-75 N); no uplift measured: fails; no loss: passes.
    rows = {row.quantity: row for row in compare(evaluate(sine(), SECTION), 250.0)}
    assert {k for k, row in rows.items() if row.passed} == {"mean", "contact_loss"}
    assert rows["uplift"].value is None and rows["uplift"].note == "not measured"


def test_any_contact_loss_fails() -> None:
    measured = mid_values(300.0)
    measured["contact_loss"] = 1e-9
    rows = {row.quantity: row for row in compare(measured, 300.0)}
    assert not rows["contact_loss"].passed
    measured["contact_loss"] = 0.0
    assert all(row.passed for row in compare(measured, 300.0))


def test_missing_or_nan_quantities_fail() -> None:
    measured: dict[str, Any] = mid_values(300.0)
    del measured["max"]
    measured["min"] = math.nan
    rows = {row.quantity: row for row in compare(measured, 300.0, note="the run failed")}
    assert not rows["max"].passed and rows["max"].note == "the run failed"
    assert not rows["min"].passed and rows["min"].value is None
    assert rows["mean"].passed and rows["mean"].note == ""


@pytest.mark.parametrize("speed", [200.0, 260.0, 0.0])
def test_speeds_without_ranges_are_rejected(speed: float) -> None:
    with pytest.raises(ValueError, match="250, 300 km/h only"):
        compare(mid_values(250.0), speed)


# -- the report --------------------------------------------------------------------------


def report(measured: dict[float, dict[str, float]]) -> ValidationReport:
    rows = [row for speed, m in measured.items() for row in compare(m, speed)]
    return ValidationReport(rows=rows, section=(240.0, 360.0))


def test_a_report_passes_only_when_every_row_does() -> None:
    good = report({250.0: mid_values(250.0), 300.0: mid_values(300.0)})
    assert good.passed and good.failures == [] and good.speeds == [250.0, 300.0]
    bad_values = mid_values(300.0)
    bad_values["mean"] = 121.0
    bad = report({250.0: mid_values(250.0), 300.0: bad_values})
    assert not bad.passed
    assert [(r.speed_kmh, r.quantity) for r in bad.failures] == [(300.0, "mean")]
    assert not ValidationReport(rows=[]).passed
    errored = report({250.0: mid_values(250.0)})
    errored.errors[300.0] = "ConvergenceError: no"
    assert not errored.passed


def test_markdown_puts_the_values_beside_the_ranges() -> None:
    values = mid_values(300.0)
    values["stat_min"] = -6.0
    text = report({250.0: mid_values(250.0), 300.0: values}).to_markdown()
    lines = text.splitlines()
    header = next(line for line in lines if line.startswith("| quantity"))
    assert header.count("km/h") == 2 and "250 km/h" in header and "300 km/h" in header
    row = next(line for line in lines if line.startswith("| statistical minimum"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells == [
        "statistical minimum, mean - 3 sigma",
        "N",
        "30.00",
        "20-40",
        "pass",
        "-6.00",
        "-5 to 20",
        "FAIL",
    ]
    loss = next(line for line in lines if line.startswith("| contact loss"))
    assert "| 0.00 | 0 | pass |" in loss
    assert "240-360 m" in text and "20 Hz" in text
    assert "1 of 16 values are outside their ranges." in text
    # header, rule and one line per quantity
    assert len([line for line in lines if line.startswith("| ")]) == 2 + len(QUANTITIES)


def test_csv_has_one_row_per_speed_and_quantity_and_reads_back_exactly(tmp_path: Path) -> None:
    values = mid_values(250.0)
    values["std"] = 0.1 + 0.2  # a float whose shortest text has 17 digits
    rep = report({250.0: values, 300.0: mid_values(300.0)})
    path = rep.to_csv(tmp_path / "table.csv")
    with path.open(encoding="utf-8", newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert list(rows[0]) == list(validation.CSV_COLUMNS)
    assert len(rows) == 2 * len(QUANTITIES)
    std = next(r for r in rows if r["speed_kmh"] == "250.0" and r["quantity"] == "std")
    assert float(std["value"]) == 0.1 + 0.2 and std["passed"] == "False"
    assert rep.table[1]["value"] == 0.1 + 0.2
    assert all(r["passed"] == "True" for r in rows if r["speed_kmh"] == "300.0")


def test_write_makes_table_md_and_table_csv(tmp_path: Path) -> None:
    rep = report({250.0: mid_values(250.0)})
    files = rep.write(tmp_path / "out")
    assert [f.name for f in files] == ["table.md", "table.csv"] and rep.files == files
    assert (tmp_path / "out" / "table.md").read_text(encoding="utf-8") == rep.to_markdown()


# -- the preset and the catenary schema (configuration only) --------------------------------


def test_preset_en50318_resolves_with_its_sourced_values() -> None:
    assert "en50318" in pantors.list_scenarios()
    cfg = pantors.resolve_config("en50318")
    wire, panto = cfg["wire"], cfg["pantograph"]
    assert wire["kind"] == "catenary"
    assert (wire["span_length"], wire["n_spans"], wire["presag"]) == (60.0, 10, 0.055)
    assert wire["dropper_positions"] == [5.0, 10.5, 17.0, 23.5, 30.0, 36.5, 43.0, 49.5, 55.0]
    cw, mw = wire["contact_wire"], wire["messenger"]
    assert (cw["mass_per_length"], cw["tension"], cw["bending_stiffness"]) == (1.35, 20000.0, 195.0)
    assert (mw["mass_per_length"], mw["tension"], mw["bending_stiffness"]) == (1.07, 16000.0, 131.7)
    # No material damping and no air drag: the schema default 0 (none) of the core.
    assert cw["damping_time"] == 0.0 and cw["drag_diameter"] == 0.0
    assert (wire["dropper_stiffness"], wire["messenger_support_stiffness"]) == (1e5, 5e4)
    assert wire["dropper_slack"] is True
    assert panto["masses"] == [7.2, 15.0]
    assert panto["stiffnesses"] == [4200.0, 50.0]
    assert panto["dampings"] == [10.0, 90.0]
    assert cfg["contact"]["stiffness"] == 50000.0
    assert cfg["body_vibration"] == {"kind": "none"} and cfg["control"] == {"kind": "none"}
    assert analysis_section(cfg) == (240.0, 360.0)
    assert cfg["x_end"] > analysis_section(cfg)[1]
    # every value is commented with its source or marked assumed: no bare assignments
    text = (Path(pantors.__file__).parent / "presets" / "en50318.toml").read_text("utf-8")
    for line in text.splitlines():
        if "=" in line and not line.lstrip().startswith("#") and "kind" not in line:
            assert "#" in line, line


def test_the_preset_runs_at_both_reference_speeds_and_is_subcritical() -> None:
    for speed in (250.0, 300.0):
        cfg = pantors.build_config(speed, scenario="en50318")
        assert config.supercritical_message(cfg) is None
    # contact wire: sqrt(20 kN / 1.35 kg/m) = 121.7 m/s = 438 km/h
    assert config.wave_speed(cfg) == pytest.approx(math.sqrt(20000.0 / 1.35))


def test_preset_round_trips_through_toml(tmp_path: Path) -> None:
    cfg = pantors.resolve_config("en50318", speed_kmh=300.0)
    path = tmp_path / "dump.toml"
    path.write_text(config.to_toml(cfg), encoding="utf-8")
    assert "[wire.contact_wire]" in path.read_text(encoding="utf-8")
    assert pantors.resolve_config(path) == cfg


def test_a_nested_key_is_overridden_by_three_part_name_and_merges() -> None:
    cfg = pantors.resolve_config("en50318", overrides={"wire.contact_wire.tension": 22000.0})
    assert cfg["wire"]["contact_wire"]["tension"] == 22000.0
    assert cfg["wire"]["contact_wire"]["mass_per_length"] == 1.35
    cfg = pantors.resolve_config("en50318", overrides={"wire.messenger": {"damping_time": 1e-4}})
    assert cfg["wire"]["messenger"]["damping_time"] == 1e-4
    assert cfg["wire"]["messenger"]["tension"] == 16000.0


def test_catenary_kind_alone_takes_the_core_defaults() -> None:
    cfg = pantors.resolve_config(overrides={"wire": {"kind": "catenary"}})
    assert cfg["wire"]["contact_wire"] == {
        "mass_per_length": 1.35,
        "tension": 20000.0,
        "axial_stiffness": 1.8e7,
        "bending_stiffness": 195.0,
        "damping_time": 0.0,
        "drag_diameter": 0.0,
        "rayleigh_alpha": 0.0,
        "rayleigh_beta": 0.0,
    }
    assert cfg["wire"]["steady_arm_stiffness"] == 400.0


def test_schema_lists_the_nested_fields() -> None:
    text = config.describe_schema()
    for name in (
        "wire.contact_wire (catenary)",
        "wire.contact_wire.tension (catenary)",
        "wire.messenger.damping_time (catenary)",
        "wire.dropper_positions (catenary)",
    ):
        assert f"`{name}`" in text


def check(exc: ConfigError, name: str, value: str, expected_part: str) -> None:
    assert exc.name == name
    assert value in str(exc) and expected_part in exc.expected and name in str(exc)


@pytest.mark.parametrize(
    ("name", "value", "expected"),
    [
        ("wire.span_length", 0.0, ">= 1"),
        ("wire.n_spans", 0, "in [1, 1000]"),
        ("wire.encumbrance", -1.0, "> 0"),
        ("wire.presag", -0.01, ">= 0"),
        ("wire.presag", 1.2, "below wire.encumbrance"),
        ("wire.dropper_positions", [5.0, 5.0], "strictly increasing"),
        ("wire.dropper_positions", [5.0, 60.0], "in (0, 60)"),
        ("wire.dropper_positions", [], "at least 1"),
        ("wire.contact_wire.tension", -20000.0, "> 0"),
        ("wire.contact_wire.tension", 9e6, "well below"),
        ("wire.messenger.bending_stiffness", -1.0, ">= 0"),
        ("wire.contact_wire.drag_diameter", 1.0, "in [0, 1)"),
        ("wire.messenger.damping_time", math.inf, ">= 0"),
        ("wire.dropper_stiffness", 0.0, "> 0"),
        ("wire.dropper_slack", 1, "true or false"),
        ("wire.steady_arm_stiffness", -300.0, ">= 0"),
        ("wire.element_length", 61.0, "at most wire.span_length"),
        ("wire.contact_wire", 5.0, "a table with the keys mass_per_length"),
    ],
)
def test_catenary_fields_are_validated_by_name(name: str, value: object, expected: str) -> None:
    with pytest.raises(ConfigError) as info:
        pantors.resolve_config("en50318", overrides={name: value})
    check(info.value, name, repr(value), expected)
    assert "by override" in str(info.value)


def test_unknown_nested_key_names_the_file(tmp_path: Path) -> None:
    path = tmp_path / "typo.toml"
    path.write_text('[wire]\nkind = "catenary"\n[wire.contact_wire]\ntensoin = 2e4\n', "utf-8")
    with pytest.raises(UnknownKeyError) as info:
        pantors.resolve_config(path)
    assert info.value.name == "wire.contact_wire.tensoin"
    assert str(path) in str(info.value) and "mass_per_length" in str(info.value)


def test_bad_nested_value_names_its_source(tmp_path: Path) -> None:
    path = tmp_path / "bad.toml"
    path.write_text('[wire]\nkind = "catenary"\n[wire.messenger]\ntension = -1.0\n', "utf-8")
    with pytest.raises(ConfigError) as info:
        pantors.resolve_config(path)
    check(info.value, "wire.messenger.tension", "-1.0", "> 0")
    assert str(path) in str(info.value)


@pytest.mark.parametrize(
    "name", ["wire.contact_wire.tension.x", "solver.dt.x", "wire.span_length.x"]
)
def test_too_deep_or_non_table_three_part_names_are_unknown(name: str) -> None:
    with pytest.raises(UnknownKeyError):
        pantors.resolve_config("en50318", overrides={name: 1.0})


def test_nested_keys_of_a_catenary_do_not_apply_to_a_trolley() -> None:
    with pytest.raises(UnknownKeyError) as info:
        pantors.resolve_config("paper2013", overrides={"wire.contact_wire.tension": 1.0})
    assert info.value.name == "wire.contact_wire" and "of kind 'trolley'" in str(info.value)


# -- the harness with a stand-in for the core -----------------------------------------------


def fake_result(speed_kmh: float, *, amplitude: float = 30.0) -> CaseResult:
    """A run over 0-400 m at the given speed: a 2.5 Hz sine about 115 N, uplift 50 mm."""
    cfg = pantors.build_config(speed_kmh, scenario="en50318")
    v = speed_kmh / 3.6
    t = DT * np.arange(round(400.0 / v / DT) + 1)
    positions = 60.0 * np.arange(11)
    disp = np.zeros((t.size, positions.size))
    disp[:, 5] = 0.05 * np.exp(-(((v * t - 300.0) / 5.0) ** 2))  # the 300 m support
    force = 115.0 + amplitude * np.sin(2 * np.pi * 2.5 * t)
    channels = {
        "time": t,
        "contact_position": v * t,
        "contact_force": force,
        "support_displacement": disp,
    }
    return CaseResult(channels, {"resolved": cfg, "support_positions": positions.tolist()})


@pytest.fixture
def fake_core(monkeypatch: pytest.MonkeyPatch) -> dict[float, Any]:
    """Replace the core: run_case gives fake_result, or raises what the dict holds."""
    plan: dict[float, Any] = {}

    def run_case(speed_kmh: float, control: Any = None, **kw: Any) -> CaseResult:
        assert kw["scenario"] == "en50318"
        outcome = plan.get(speed_kmh)
        if isinstance(outcome, Exception):
            raise outcome
        return fake_result(speed_kmh)

    monkeypatch.setattr(validation, "run_case", run_case)
    monkeypatch.setattr(validation, "_check_core_accepts", lambda cfg: None)
    return plan


def test_validate_en50318_evaluates_every_speed(
    fake_core: dict[float, Any], tmp_path: Path
) -> None:
    rep = pantors.validate_en50318(out=tmp_path)
    assert rep.speeds == [250.0, 300.0] and rep.section == (240.0, 360.0)
    assert sorted(rep.results) == [250.0, 300.0] and not rep.errors
    for speed in (250.0, 300.0):
        expected = evaluate(fake_result(speed), (240.0, 360.0))
        got = {row.quantity: row.value for row in rep.rows if row.speed_kmh == speed}
        assert got == expected
        assert got["uplift"] == pytest.approx(50.0, rel=1e-6)
    assert not rep.passed  # a 30 N sine is not the reference pantograph
    assert (tmp_path / "table.md").exists() and (tmp_path / "table.csv").exists()


def test_progress_bar_counts_the_runs(
    fake_core: dict[float, Any], capsys: pytest.CaptureFixture[str]
) -> None:
    # Reference: the two reference speeds; the bar (tqdm, on stderr) ends at 2/2 runs,
    # and nothing is printed without progress=True.
    pantors.validate_en50318(progress=True)
    err = capsys.readouterr().err
    assert "EN 50318" in err and "2/2" in err and "km/h done" in err
    pantors.validate_en50318()
    assert capsys.readouterr().err == ""


def test_cli_validate_shows_progress_unless_told_not_to(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    seen: list[bool] = []

    def fake(speeds: Any, **kw: Any) -> ValidationReport:
        seen.append(kw["progress"])
        return report({s: mid_values(s) for s in speeds})

    monkeypatch.setattr(validation, "validate_en50318", fake)
    assert main(["validate", "en50318"]) == 0
    assert main(["validate", "en50318", "--no-progress"]) == 0
    assert seen == [True, False]


def test_a_failed_run_fails_its_rows_and_the_others_still_count(
    fake_core: dict[float, Any],
) -> None:
    fake_core[300.0] = ConvergenceError("did not converge", 1.5, 7500, 1e-3)
    rep = pantors.validate_en50318()
    assert list(rep.errors) == [300.0] and "ConvergenceError" in rep.errors[300.0]
    rows300 = [row for row in rep.rows if row.speed_kmh == 300.0]
    assert len(rows300) == len(QUANTITIES) and not any(row.passed for row in rows300)
    assert all("the run failed" in row.note for row in rows300)
    assert sorted(rep.results) == [250.0]
    assert "300 km/h did not run" in rep.to_markdown()


def test_bad_speeds_and_overrides_fail_before_any_run(fake_core: dict[float, Any]) -> None:
    with pytest.raises(ValueError, match="only"):
        pantors.validate_en50318(speeds=(250, 320))
    with pytest.raises(UnknownKeyError):
        pantors.validate_en50318(overrides={"wire.tensoin": 1.0})


def test_core_rejection_of_the_catenary_is_reported_as_wire_kind() -> None:
    # What the core built before the catenary model says, and what the harness makes of it.
    old = ConfigError(
        "invalid parameter `config` = unknown variant `catenary`, expected one of "
        "`trolley`, `rigid`, `free`",
        "config",
        "",
        "valid case JSON",
    )
    assert validation._core_rejects_catenary(old)
    assert validation._core_rejects_catenary(ConfigError("x", "wire.kind"))
    assert not validation._core_rejects_catenary(ConfigError("x", "wire.span_length"))


# -- the command line -----------------------------------------------------------------------


def test_cli_parses_the_validate_command() -> None:
    args = build_parser().parse_args(["validate", "en50318"])
    assert (args.command, args.case, args.speeds, args.out) == ("validate", "en50318", None, None)
    assert args.scenario == "en50318" and args.overrides is None and args.workers is None
    args = build_parser().parse_args(
        [
            "validate",
            "en50318",
            "--speeds",
            "250",
            "300",
            "--out",
            "d",
            "--workers",
            "2",
            "--set",
            "solver.dt=1e-4",
        ]
    )
    assert args.speeds == [250.0, 300.0] and args.out == Path("d") and args.workers == 2
    assert args.overrides == ["solver.dt=1e-4"]


def test_cli_rejects_an_unknown_case(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as info:
        main(["validate", "en50317"])
    assert info.value.code == 2
    assert "en50318" in capsys.readouterr().err


def test_cli_speed_without_ranges_exits_2(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["validate", "en50318", "--speeds", "200"]) == 2
    assert "250, 300 km/h only" in capsys.readouterr().err


@pytest.mark.parametrize("passed", [True, False])
def test_cli_prints_the_table_and_exits_by_the_verdict(
    passed: bool,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    # With --out the cases run through the study engine into OUT/cases.zarr; the engine is
    # replaced here by a fake that returns the report (the real one: test_study.py).
    import types

    from pantors.study import reports

    calls: list[dict[str, Any]] = []

    def fake(store: Path, speeds: Any, **kw: Any) -> ValidationReport:
        calls.append({"store": store, "speeds": list(speeds), **kw})
        values = {s: mid_values(s) for s in speeds}
        if not passed:
            values[300.0]["min"] = 0.0
        rep = report(values)
        rep.study_run = types.SimpleNamespace(computed=2, skipped=0)
        return rep

    monkeypatch.setattr(reports, "validate_en50318_study", fake)
    code = main(["validate", "en50318", "--out", str(tmp_path), "--set", "solver.dt=1e-4"])
    assert code == (0 if passed else 1)
    out = capsys.readouterr().out
    assert "| mean contact force | N |" in out and "table.csv" in out
    assert calls[0]["speeds"] == [250.0, 300.0] and calls[0]["overrides"] == {"solver.dt": 1e-4}
    assert calls[0]["store"] == tmp_path / "cases.zarr" and calls[0]["client"] is None
    assert "2 case(s) run, 0 finished before" in out
    assert (tmp_path / "table.md").is_file() and (tmp_path / "table.csv").is_file()
    assert ("FAIL" in out) is not passed
    # An existing table is refused before any case runs, unless --overwrite.
    assert main(["validate", "en50318", "--out", str(tmp_path)]) == 2
    assert "table.md" in capsys.readouterr().err and len(calls) == 1
    # A cluster needs a store.
    assert main(["validate", "en50318", "--scheduler", "tcp://127.0.0.1:1"]) == 2
    assert "--scheduler needs --out or --store" in capsys.readouterr().err


# -- against the compiled core ----------------------------------------------------------------


def run_or_skip(fn: Callable[[], T]) -> T:
    """Call fn; skip when the compiled core does not accept wire.kind = 'catenary' yet."""
    try:
        return fn()
    except ConfigError as exc:
        if validation._core_rejects_catenary(exc):
            pytest.skip(f"the compiled core rejects wire.kind 'catenary' (rebuild it): {exc}")
        raise


def same(a: Any, b: Any) -> bool:
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, float) or isinstance(b, float):
        return math.isclose(a, b, rel_tol=1e-12, abs_tol=0.0)
    return bool(a == b)


@pytest.mark.core
def test_python_catenary_defaults_are_the_cores() -> None:
    cfg = pantors.resolve_config(overrides={"wire": {"kind": "catenary"}})
    core = _native.core("validate_config_json")
    resolved = json.loads(run_or_skip(lambda: core.validate_config_json(config.to_json(cfg))))
    # Both layers read the defaults from the core's schema: equal key by key (the zeros
    # of damping_time, drag_diameter and the Rayleigh coefficients included).
    wire = resolved["wire"]
    assert same(wire, cfg["wire"]), (wire, cfg["wire"])


@pytest.mark.core
def test_the_core_accepts_the_preset() -> None:
    core = _native.core("validate_config_json")
    cfg = pantors.resolve_config("en50318")
    run_or_skip(lambda: core.validate_config_json(config.to_json(cfg)))


@pytest.mark.core
def test_a_short_catenary_run_gives_a_full_table(tmp_path: Path) -> None:
    # Two spans (the section is then both of them, 0-120 m) at 300 km/h: a smoke test of the
    # whole chain against the core, not of the values.
    rep = run_or_skip(
        lambda: pantors.validate_en50318(
            speeds=(300,), out=tmp_path, overrides={"wire.n_spans": 2, "x_end": 120.0}
        )
    )
    assert rep.section == (0.0, 120.0) and not rep.errors
    assert len(rep.rows) == len(QUANTITIES)
    values = {row.quantity: row.value for row in rep.rows}
    for key in ("mean", "std", "max", "min", "contact_loss"):
        assert values[key] is not None and math.isfinite(values[key])
    assert (tmp_path / "table.md").exists()
