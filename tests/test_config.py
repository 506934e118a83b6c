"""Scenarios, overrides and validation (pure Python: no compiled extension needed).

Every error path of issue 4 section 5 has its own test; each checks the exception class
(a ValueError subclass), the dotted field name it carries and that the message names the
field, the value and the valid range.
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest

import pantors
from pantors import config
from pantors.config import resolve_config
from pantors.errors import (
    ConfigError,
    ScenarioFileError,
    UnknownControlError,
    UnknownKeyError,
)


def check_error(exc: ConfigError, name: str, value: str, expected_part: str) -> None:
    assert isinstance(exc, ValueError)
    assert exc.name == name
    assert exc.value == value
    assert expected_part in exc.expected
    text = str(exc)
    assert name in text and value in text and expected_part in text


# -- presets and defaults -------------------------------------------------------------


def test_presets_list_paper2013() -> None:
    assert "paper2013" in pantors.list_scenarios()


def test_paper2013_has_the_papers_tables() -> None:
    # Table 1 and Table 2 of Abdullah et al. (2013), as written in the preset.
    cfg = resolve_config("paper2013")
    wire, panto, contact = cfg["wire"], cfg["pantograph"], cfg["contact"]
    assert (wire["span_length"], wire["n_spans"], wire["holders_per_span"]) == (50.0, 2, 10)
    assert wire["diameter"] == 15.49e-3
    assert (wire["youngs_modulus"], wire["density"], wire["tension"]) == (130e9, 8920.0, 19600.0)
    assert (wire["damping_parameter"], wire["drag_coefficient"]) == (3.239e7, 0.8)
    assert (wire["fluid_density"], wire["gravity"]) == (1.2929, 9.8)
    assert panto["masses"] == [12.0, 5.0, 10.38]
    assert panto["stiffnesses"] == [32992.0, 14544.0, 611.85]
    assert panto["dampings"] == [12.31, 0.11, 50.92]
    assert (contact["stiffness"], contact["damping"]) == (39000.0, 120.0)
    assert panto["static_force"] == 54.0


def test_preset_equals_the_schema_defaults() -> None:
    # The preset writes out every default; the two must not drift apart.
    assert resolve_config("paper2013") == resolve_config(None)


def test_absent_optional_values_are_omitted() -> None:
    cfg = resolve_config("paper2013")
    assert "x_end" not in cfg and "duration" not in cfg
    assert cfg["control"] == {"kind": "none"}
    assert "null" not in config.to_json(cfg)


def test_wave_speed_of_table_1_is_about_389_kmh() -> None:
    # sqrt(T / (rho * pi d^2 / 4)) with Table 1: 108.0 m/s = 388.7 km/h.
    c = config.wave_speed(resolve_config("paper2013"))
    assert c * 3.6 == pytest.approx(388.73, abs=0.01)
    assert config.supercritical_message(resolve_config(speed_kmh=380.0)) is None
    assert "supercritical" in config.supercritical_message(resolve_config(speed_kmh=400.0))


# -- user files -----------------------------------------------------------------------


def test_user_toml_file_is_layered_over_the_defaults(tmp_path: Path) -> None:
    path = tmp_path / "mine.toml"
    path.write_text("speed_kmh = 250.0\n[solver]\ndt = 5e-5\n", encoding="utf-8")
    cfg = resolve_config(path)
    assert cfg["speed_kmh"] == 250.0 and cfg["solver"]["dt"] == 5e-5
    assert cfg["wire"] == resolve_config(None)["wire"]
    assert resolve_config(str(path)) == cfg


def test_to_toml_round_trips(tmp_path: Path) -> None:
    cfg = resolve_config(
        speed_kmh=320.0, overrides={"x_end": 60.0, "control": {"kind": "vc", "saturation": 80}}
    )
    path = tmp_path / "dump.toml"
    path.write_text(config.to_toml(cfg), encoding="utf-8")
    assert resolve_config(path) == cfg


def test_a_mapping_is_a_scenario() -> None:
    cfg = resolve_config({"wire": {"n_spans": 4}})
    assert cfg["wire"]["n_spans"] == 4


# -- overrides ------------------------------------------------------------------------


def test_overrides_by_dotted_name_and_by_keyword_agree() -> None:
    a = pantors.build_config(300, overrides={"solver.dt": 5e-5, "x_end": 10.0})
    b = pantors.build_config(300, solver__dt=5e-5, x_end=10.0)
    assert a == b
    assert a["solver"]["dt"] == 5e-5 and a["x_end"] == 10.0


def test_override_of_a_whole_section() -> None:
    cfg = resolve_config(overrides={"body_vibration": {"kind": "none"}})
    assert cfg["body_vibration"] == {"kind": "none"}


def test_changing_a_kind_starts_the_section_afresh() -> None:
    # paper2013 sets psd with frequencies, psd, f_min, ...; kind "none" drops them.
    assert resolve_config(overrides={"body_vibration.kind": "none"})["body_vibration"] == {
        "kind": "none"
    }
    cfg = resolve_config(
        overrides={
            "body_vibration.kind": "displacement",
            "body_vibration.times": [0.0, 1.0],
            "body_vibration.values": [0.0, 0.001],
        }
    )
    assert cfg["body_vibration"] == {
        "kind": "displacement",
        "times": [0.0, 1.0],
        "values": [0.0, 0.001],
    }


def test_the_same_kind_merges() -> None:
    cfg = resolve_config(overrides={"body_vibration.df": 0.05})
    assert cfg["body_vibration"]["df"] == 0.05
    assert cfg["body_vibration"]["f_max"] == 16.0


def test_control_argument_and_control_overrides() -> None:
    cfg = pantors.build_config(300, "vc", control__saturation=100.0)
    assert cfg["control"] == {"kind": "vc", "saturation": 100.0}


def test_control_none_keeps_the_scenarios_control(tmp_path: Path) -> None:
    path = tmp_path / "vc.toml"
    path.write_text('[control]\nkind = "vc"\n', encoding="utf-8")
    assert pantors.build_config(300, scenario=path)["control"]["kind"] == "vc"
    assert pantors.build_config(300, "none", scenario=path)["control"] == {"kind": "none"}


def test_parse_assignment_reads_toml_values() -> None:
    assert config.parse_assignment("solver.dt=5e-5") == ("solver.dt", 5e-5)
    assert config.parse_assignment("wire.n_spans = 3") == ("wire.n_spans", 3)
    assert config.parse_assignment("wire.holder_slack=true") == ("wire.holder_slack", True)
    assert config.parse_assignment("pantograph.masses=[1, 2, 3.5]") == (
        "pantograph.masses",
        [1, 2, 3.5],
    )
    assert config.parse_assignment("control.kind=vc") == ("control.kind", "vc")
    assert config.parse_assignment('control.kind="vc"') == ("control.kind", "vc")
    with pytest.raises(ConfigError, match="name=value"):
        config.parse_assignment("solver.dt")


def test_describe_schema_lists_every_field() -> None:
    text = config.describe_schema()
    names = ("speed_kmh", "wire.tension (trolley)", "solver.dt", "control.num (transfer_function)")
    for name in names:
        assert f"`{name}`" in text


# -- error paths of issue 4, section 5 -------------------------------------------------


def test_negative_speed_is_rejected() -> None:
    with pytest.raises(ConfigError) as info:
        resolve_config(speed_kmh=-10.0)
    check_error(info.value, "speed_kmh", "-10.0", "in [0, 1000]")


@pytest.mark.parametrize("speed", [math.nan, math.inf, -math.inf])
def test_non_finite_speed_is_rejected(speed: float) -> None:
    with pytest.raises(ConfigError) as info:
        resolve_config(speed_kmh=speed)
    check_error(info.value, "speed_kmh", repr(speed), "finite")


def test_speed_of_wrong_type_is_rejected() -> None:
    with pytest.raises(ConfigError) as info:
        resolve_config(speed_kmh="fast")  # type: ignore[arg-type]
    check_error(info.value, "speed_kmh", "'fast'", "finite number")


def test_stationary_run_needs_a_duration() -> None:
    with pytest.raises(ConfigError) as info:
        resolve_config(speed_kmh=0.0)
    assert info.value.name == "duration"
    assert "speed_kmh = 0" in str(info.value) and "duration" in str(info.value)
    assert resolve_config(speed_kmh=0.0, overrides={"duration": 1.0})["duration"] == 1.0


def test_unknown_control_lists_the_valid_ones() -> None:
    with pytest.raises(UnknownControlError) as info:
        pantors.build_config(300, "pid")
    exc = info.value
    assert isinstance(exc, ConfigError) and isinstance(exc, ValueError)
    assert exc.name == "control" and exc.value == "'pid'"
    assert {"none", "vc"} <= set(exc.valid)
    assert "'none'" in str(exc) and "'vc'" in str(exc)


def test_unknown_control_kind_in_a_table() -> None:
    with pytest.raises(UnknownControlError) as info:
        pantors.build_config(300, {"kind": "pid"})
    assert info.value.name == "control.kind"


def test_unknown_control_object() -> None:
    with pytest.raises(UnknownControlError):
        pantors.build_config(300, 42)


@pytest.mark.parametrize("masses", [[12.0, 0.0, 10.38], [12.0, -5.0, 10.38]])
def test_non_positive_masses_are_rejected(masses: list[float]) -> None:
    with pytest.raises(ConfigError) as info:
        resolve_config(overrides={"pantograph.masses": masses})
    check_error(info.value, "pantograph.masses", repr(masses), "[0.001, 1e+06]")
    assert "kg" in info.value.expected


@pytest.mark.parametrize(
    ("name", "value", "expected"),
    [
        ("pantograph.stiffnesses", [32992.0, 0.0, 611.85], "in (0, 1e+09]"),
        ("pantograph.stiffnesses", [32992.0, 14544.0, -1.0], "in (0, 1e+09]"),
        ("contact.stiffness", 0.0, "in [1000, 1e+10]"),
        ("wire.tension", -19600.0, ">= 1000"),
        ("wire.youngs_modulus", 0.0, "in [1e+09, 1e+12]"),
    ],
)
def test_non_positive_stiffnesses_are_rejected(name: str, value: object, expected: str) -> None:
    with pytest.raises(ConfigError) as info:
        resolve_config(overrides={name: value})
    check_error(info.value, name, repr(value), expected)


@pytest.mark.parametrize("dt", [0.0, -1e-4, math.nan, math.inf])
def test_dt_not_positive_is_rejected(dt: float) -> None:
    with pytest.raises(ConfigError) as info:
        resolve_config(overrides={"solver.dt": dt})
    check_error(info.value, "solver.dt", repr(dt), "> 0")


def test_output_interval_below_dt_is_rejected() -> None:
    with pytest.raises(ConfigError) as info:
        resolve_config(overrides={"solver.dt": 1e-3, "output.interval": 1e-4})
    check_error(info.value, "output.interval", "0.0001", ">= solver.dt")


def test_unknown_key_in_an_override() -> None:
    with pytest.raises(UnknownKeyError) as info:
        resolve_config(overrides={"solver.dtt": 1e-4})
    assert info.value.name == "solver.dtt"
    assert "dt" in str(info.value)  # the valid keys are listed


def test_unknown_section_in_an_override() -> None:
    with pytest.raises(UnknownKeyError) as info:
        resolve_config(overrides={"solvers.dt": 1e-4})
    assert info.value.name == "solvers"


def test_unknown_key_of_another_kind() -> None:
    with pytest.raises(UnknownKeyError) as info:
        pantors.build_config(300, "vc", control__num=[1.0])
    assert info.value.name == "control.num"
    assert "of kind 'vc'" in str(info.value)


def test_too_deep_override_name() -> None:
    with pytest.raises(UnknownKeyError):
        resolve_config(overrides={"solver.dt.x": 1.0})


def test_unknown_key_in_a_file_names_the_file(tmp_path: Path) -> None:
    path = tmp_path / "typo.toml"
    path.write_text("[wire]\ntensoin = 20000.0\n", encoding="utf-8")
    with pytest.raises(UnknownKeyError) as info:
        resolve_config(path)
    assert info.value.name == "wire.tensoin"
    assert str(path) in str(info.value)


def test_the_removed_lever_length_is_an_unknown_key(tmp_path: Path) -> None:
    # control.lever_length was accepted and validated but changed nothing; an old
    # scenario file that sets it fails like any other unknown key.
    path = tmp_path / "old.toml"
    path.write_text('[control]\nkind = "vc"\nlever_length = 1.0\n', encoding="utf-8")
    with pytest.raises(UnknownKeyError) as info:
        resolve_config(path)
    assert info.value.name == "control.lever_length"
    assert str(path) in str(info.value)


def test_bad_value_in_a_file_names_the_file(tmp_path: Path) -> None:
    path = tmp_path / "bad.toml"
    path.write_text("[solver]\ndt = -1.0\n", encoding="utf-8")
    with pytest.raises(ConfigError) as info:
        resolve_config(path)
    check_error(info.value, "solver.dt", "-1.0", "> 0")
    assert str(path) in str(info.value)


def test_bad_toml_names_the_file_and_the_parser_message(tmp_path: Path) -> None:
    path = tmp_path / "broken.toml"
    path.write_text("[solver]\ndt = = 1e-4\n", encoding="utf-8")
    with pytest.raises(ScenarioFileError) as info:
        resolve_config(path)
    exc = info.value
    assert isinstance(exc, ConfigError) and isinstance(exc, ValueError)
    assert exc.path == str(path)
    assert str(path) in str(exc) and "not valid TOML" in str(exc)
    assert "line 2" in str(exc)  # the parser's own message


def test_missing_scenario_file(tmp_path: Path) -> None:
    with pytest.raises(ScenarioFileError) as info:
        resolve_config(tmp_path / "nope.toml")
    assert "nope.toml" in str(info.value)


def test_unknown_preset_lists_the_presets() -> None:
    with pytest.raises(ScenarioFileError) as info:
        resolve_config("paper2031")
    assert "paper2013" in str(info.value)


@pytest.mark.parametrize(
    ("name", "value", "expected"),
    [
        ("wire.n_spans", 2.5, "integer"),
        ("wire.n_spans", 0, "in [1, 1000]"),
        ("wire.holder_slack", "yes", "true or false"),
        ("wire.kind", "stitched", "'trolley'"),
        ("solver.rho_inf", 1.5, "in [0, 1]"),
        ("solver.max_iterations", 0, "in [1, 1000]"),
        ("solver.tolerance", 0.0, "in (0, 1)"),
        ("speed_kmh", 1200.0, "in [0, 1000]"),
        ("duration", 4000.0, "in (0, 3600]"),
        ("body_vibration.df", -0.001, "> 0"),
        ("pantograph.masses", [], "at least 1"),
        ("pantograph.masses", 12.0, "a list"),
    ],
)
def test_wrong_types_and_ranges(name: str, value: object, expected: str) -> None:
    with pytest.raises(ConfigError) as info:
        resolve_config(overrides={name: value})
    check_error(info.value, name, repr(value), expected)


def test_pantograph_lists_must_have_one_value_per_mass() -> None:
    with pytest.raises(ConfigError) as info:
        resolve_config(overrides={"pantograph.dampings": [1.0, 2.0]})
    assert info.value.name == "pantograph.dampings"
    assert "3 values" in str(info.value)


def test_positions_must_lie_on_the_line() -> None:
    with pytest.raises(ConfigError) as info:
        resolve_config(overrides={"x_end": 150.0})
    check_error(info.value, "x_end", "150.0", "100")
    with pytest.raises(ConfigError) as info:
        resolve_config(overrides={"x_start": 100.0})
    assert info.value.name == "x_start"
    with pytest.raises(ConfigError) as info:
        resolve_config(overrides={"x_start": 20.0, "x_end": 10.0})
    assert info.value.name == "x_end"


def test_duration_must_keep_the_contact_point_on_the_line() -> None:
    # 300 km/h from x = 0 on the 100 m line: at most 1.2 s.
    with pytest.raises(ConfigError) as info:
        resolve_config(speed_kmh=300.0, overrides={"duration": 2.0})
    check_error(info.value, "duration", "2.0", "<= 1.2")
    assert resolve_config(speed_kmh=300.0, overrides={"duration": 1.0})["duration"] == 1.0


def test_rigid_track_is_a_wire_kind() -> None:
    cfg = resolve_config(overrides={"wire": {"kind": "rigid", "amplitude": 0.01}})
    assert cfg["wire"] == {"kind": "rigid", "amplitude": 0.01, "wavelength": 10.0, "length": 100.0}
    assert config.wave_speed(cfg) == math.inf
    assert config.supercritical_message(resolve_config(cfg, speed_kmh=900.0)) is None
    with pytest.raises(UnknownKeyError):
        resolve_config(overrides={"wire": {"kind": "rigid", "tension": 1.0}})


def test_actuator_bandwidth_must_be_below_nyquist() -> None:
    # dt = 1e-4 s: Nyquist 5000 Hz.
    with pytest.raises(ConfigError) as info:
        pantors.build_config(300, "vc", solver__dt=1e-4, control__actuator_bandwidth_hz=6000.0)
    check_error(info.value, "control.actuator_bandwidth_hz", "6000.0", "(0, 5000)")


def test_accelerometer_record_must_be_uniform() -> None:
    bv = {"kind": "acceleration", "times": [0.0, 0.1, 0.3], "values": [0.0, 0.0, 0.0]}
    with pytest.raises(ConfigError) as info:
        resolve_config(overrides={"body_vibration": bv})
    assert info.value.name == "body_vibration.times"
    bv = {"kind": "acceleration", "times": [0.0, 0.1, 0.2], "values": [0.0, 0.0, 0.0]}
    assert resolve_config(overrides={"body_vibration": bv})["body_vibration"]["highpass_hz"] == 0.3
    with pytest.raises(ConfigError) as info:
        resolve_config(overrides={"body_vibration": {**bv, "highpass_hz": 6.0}})
    assert info.value.name == "body_vibration.highpass_hz"


def test_random_sine_band_must_be_ordered() -> None:
    with pytest.raises(ConfigError) as info:
        resolve_config(overrides={"body_vibration.f_max": 0.2})
    assert info.value.name == "body_vibration.f_max"


def test_measured_body_motion_needs_its_samples() -> None:
    with pytest.raises(ConfigError) as info:
        resolve_config(overrides={"body_vibration.kind": "displacement"})
    assert info.value.name == "body_vibration.times"
    with pytest.raises(ConfigError) as info:
        resolve_config(
            overrides={
                "body_vibration.kind": "acceleration",
                "body_vibration.times": [0.0, 1.0, 0.5],
                "body_vibration.values": [0.0, 0.0, 0.0],
            }
        )
    assert info.value.name == "body_vibration.times"


def test_transfer_function_must_be_proper() -> None:
    improper = {"kind": "transfer_function", "num": [1.0, 0.0, 0.0], "den": [1.0, 1.0]}
    with pytest.raises(ConfigError) as info:
        pantors.build_config(300, improper)
    assert info.value.name == "control.num"
    with pytest.raises(ConfigError) as info:
        pantors.build_config(300, {"kind": "transfer_function", "num": [1.0], "den": [0.0, 1.0]})
    assert info.value.name == "control.den"


def test_controller_input_is_checked() -> None:
    # The constructor checks its arguments (issue 15: one error contract).
    with pytest.raises(ConfigError) as info:
        pantors.TransferFunctionController([1.0], [1.0, 1.0], input="wind")
    check_error(info.value, "control.input", "'wind'", "'body_displacement'")
    with pytest.raises(ConfigError) as info:
        pantors.build_config(
            300, {"kind": "transfer_function", "num": [1.0], "den": [1.0, 1.0], "input": "wind"}
        )
    check_error(info.value, "control.input", "'wind'", "'body_displacement'")


def test_state_space_shapes_are_checked() -> None:
    with pytest.raises(ConfigError) as info:
        pantors.StateSpaceController([[0.0, 1.0]], [1.0], [1.0])
    assert info.value.name == "control.a"
    with pytest.raises(ConfigError) as info:
        pantors.StateSpaceController([[-1.0, 0.0], [0.0, -2.0]], [1.0, 1.0], [1.0, 1.0, 1.0])
    assert info.value.name == "control.c"


def test_a_pure_gain_state_space_has_no_states() -> None:
    cfg = pantors.build_config(300, pantors.StateSpaceController([], [], [], 2.0))
    assert cfg["control"]["a"] == [] and cfg["control"]["d"] == 2.0


def test_speed_given_twice_is_an_error() -> None:
    with pytest.raises(ConfigError, match="both"):
        pantors.build_config(300, overrides={"speed_kmh": 200})
