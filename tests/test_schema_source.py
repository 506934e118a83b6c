"""One source of truth for the configuration (issue 13): the schema is the core's.

References: the core's own description of its configuration types
(``pantors._core.schema_json``, built from the Rust types' ``SCHEMA`` constants and their
serde defaults; crates/panto/tests/test_schema.rs checks that it covers every field of every
type) and the core's parse of the preset files (``pantors._core.preset_json``). Exact
comparisons: nothing is recomputed, so any difference is a second copy that drifted.
"""

from __future__ import annotations

import ast
import json
from pathlib import Path
from typing import Any

import pytest

import pantors
from pantors import _native, config
from pantors.errors import ConfigError
from test_validation import same

pytestmark = pytest.mark.core

PACKAGE = Path(pantors.__file__).parent


def core_schema() -> dict[str, Any]:
    return json.loads(_native.core("schema_json").schema_json())


def core_tables() -> list[tuple[str, str | None, dict[str, Any]]]:
    doc = core_schema()
    out: list[tuple[str, str | None, dict[str, Any]]] = [("", None, doc["top"])]
    for name, sec in doc["sections"].items():
        if sec["tagged"]:
            out += [(name, kind, fields) for kind, fields in sec["kinds"].items()]
        else:
            out.append((name, None, sec["fields"]))
    return out


def python_fields(section: str, kind: str | None) -> dict[str, config.Field]:
    s = config.schema()
    if not section:
        return s.top
    if kind is None:
        return s.plain[section]
    return s.tagged[section].kinds[kind]


def compare(path: str, core: dict[str, Any], py: dict[str, config.Field]) -> int:
    assert list(core) == list(py), path
    n = 0
    for name, spec in core.items():
        f = py[name]
        where = f"{path}.{name}"
        assert f.kind == spec["kind"], where
        assert (f.low, f.low_open, f.high, f.high_open) == (
            spec["low"],
            spec["low_open"],
            spec["high"],
            spec["high_open"],
        ), where
        assert (f.choices, f.min_len, f.unit, f.doc) == (
            tuple(spec["choices"]),
            spec["min_len"],
            spec["unit"],
            spec["doc"],
        ), where
        if spec.get("required"):
            assert f.default is config._REQUIRED, where
        elif "default" in spec:
            assert f.default == spec["default"], where
        else:
            assert f.optional, where
        n += 1
        if spec["kind"] == "table":
            n += compare(where, spec["fields"], f.fields or {})
    return n


def test_every_core_field_is_in_the_python_schema_with_its_default_and_range() -> None:
    count = sum(compare(f"{s}[{k}]", fields, python_fields(s, k)) for s, k, fields in core_tables())
    doc = core_schema()
    s = config.schema()
    assert list(s.sections) == doc["order"]
    for name, sec in doc["sections"].items():
        if sec["tagged"]:
            assert s.tagged[name].default_kind == sec["default_kind"]
            assert list(s.tagged[name].kinds) == list(sec["kinds"])
    assert doc["limits"]["MAX_PSD_POINTS"] == config.MAX_PSD_POINTS
    assert tuple(doc["limits"]["NET_UPLIFT"]) == config.NET_UPLIFT
    # The free wire kind of the core is a Python kind too.
    assert "free" in config.WIRE_KINDS
    assert count > 120


def test_python_holds_no_second_copy_of_the_schema() -> None:
    # No module of the package constructs a Field other than from the core's description
    # (config._field) or as the kind selector of a tagged section (kind_field).
    makers: list[str] = []
    for path in PACKAGE.rglob("*.py"):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            if not isinstance(node, ast.FunctionDef):
                continue
            for call in ast.walk(node):
                if (
                    isinstance(call, ast.Call)
                    and isinstance(call.func, ast.Name)
                    and call.func.id == "Field"
                ):
                    makers.append(f"{path.relative_to(PACKAGE)}:{node.name}")
    assert sorted(makers) == ["config.py:_field", "config.py:kind_field"]
    # No module-level Field either (a hand-written table would be one).
    for path in PACKAGE.rglob("*.py"):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in tree.body:
            calls = [
                c
                for c in ast.walk(node)
                if isinstance(c, ast.Call) and isinstance(c.func, ast.Name) and c.func.id == "Field"
            ]
            if not isinstance(node, (ast.FunctionDef, ast.ClassDef)):
                assert not calls, f"{path}: a Field at module level"


def test_python_validation_follows_a_changed_core_schema(monkeypatch: pytest.MonkeyPatch) -> None:
    # Derivation, not a copy: a core that described another default and range would be
    # followed by the Python layer without any Python change.
    doc = core_schema()
    tension = doc["sections"]["wire"]["kinds"]["trolley"]["tension"]
    tension["default"], tension["low"] = 25000.0, 21000.0

    class FakeCore:
        @staticmethod
        def schema_json() -> str:
            return json.dumps(doc)

    monkeypatch.setattr(config._native, "core", lambda function=None: FakeCore)
    config.schema.cache_clear()
    try:
        assert config.validate_config({})["wire"]["tension"] == 25000.0
        with pytest.raises(ConfigError, match=r"wire\.tension.*>= 21000"):
            config.validate_config({"wire": {"tension": 20000.0}})
    finally:
        monkeypatch.undo()
        config.schema.cache_clear()
    assert config.validate_config({})["wire"]["tension"] == 19600.0


@pytest.mark.parametrize("name", ["paper2013", "en50318"])
def test_a_preset_is_the_same_in_both_languages(name: str) -> None:
    # Reference: the core's parse of the same TOML file (embedded in the core with
    # include_str!, read by Python from pantors/presets): equal to 1e-12 relative (floats
    # are written and parsed as JSON by both).
    rust = json.loads(_native.core("preset_json").preset_json(name))
    py = json.loads(config.to_json(pantors.resolve_config(name)))
    assert same(py, rust), (py, rust)
    assert set(config.schema().presets) == set(config.list_scenarios())


def test_paper2013_is_the_schema_default_with_body_vibration() -> None:
    cfg = pantors.resolve_config("paper2013")
    assert same(cfg, config.validate_config({}))
    assert cfg["body_vibration"]["kind"] == "psd"


def test_the_free_wire_kind_resolves_and_runs() -> None:
    cfg = pantors.resolve_config(overrides={"wire": {"kind": "free", "length": 20.0}})
    assert cfg["wire"] == {"kind": "free", "length": 20.0}
    r = pantors.run_case(100.0, control="vc", overrides={"wire.kind": "free", "wire.length": 5.0})
    assert r.time[-1] == pytest.approx(5.0 / (100.0 / 3.6), abs=2e-3)


def _outside(field: config.Field) -> list[float]:
    bad: list[float] = []
    for bound, open_, below in (
        (field.low, field.low_open, True),
        (field.high, field.high_open, False),
    ):
        if bound is None:
            continue
        if field.kind == "int":
            bad.append(int(bound) - 1 if below else int(bound) + 1)
        elif open_:
            bad.append(bound)
        else:
            step = abs(bound) * 1e-9 or 1e-9
            bad.append(bound - step if below else bound + step)
    return [b for b in bad if not (field.kind == "int" and b < 0)]


def test_each_bound_is_refused_by_python_and_by_the_core_naming_the_field() -> None:
    # For every numeric field of every section and kind, a value just outside the schema's
    # range is refused by the Python layer (ConfigError naming the field) and, sent past it,
    # by the core (its validation is the same schema's).
    core = _native.core("validate_config_json")
    probed = 0
    for section, kind, _ in core_tables():
        fields = python_fields(section, kind)
        base: dict[str, Any] = {"wire": {"kind": "catenary"}} if kind == "catenary" else {}
        if kind is not None and kind != "catenary":
            base = {section: {"kind": kind}}
            if any(f.default is config._REQUIRED for f in fields.values()):
                continue  # record kinds: their times and values have no default
        for name, f in fields.items():
            subs = [(name, f)] if f.kind != "table" else list(f.fields.items()) if f.fields else []
            for sub, g in subs:
                if g.kind not in ("float", "int", "floats"):
                    continue
                path = name if sub == name else f"{name}.{sub}"
                for bad in _outside(g):
                    value: Any = [bad, bad] if g.kind == "floats" else bad
                    dotted = f"{section}.{path}" if section else path
                    with pytest.raises(ConfigError) as exc:
                        pantors.resolve_config(base or None, overrides={dotted: value})
                    assert exc.value.name == dotted, (dotted, value, exc.value)
                    good = pantors.resolve_config(base or None)
                    table = good[section] if section else good
                    for key in path.split(".")[:-1]:
                        table = table[key]
                    table[path.split(".")[-1]] = value
                    with pytest.raises(ConfigError) as exc:
                        core.validate_config_json(json.dumps(good))
                    assert dotted in str(exc.value), (dotted, value, exc.value)
                    probed += 1
    assert probed > 80
