"""Scenarios: the configuration schema, TOML presets, overrides and validation.

A configuration is a nested mapping with a few top-level keys (``speed_kmh``, ``x_start``,
``x_end``, ``duration``) and the sections ``wire``, ``pantograph``, ``contact``,
``body_vibration``, ``control``, ``solver`` and ``output``. Its values are resolved in
layers, each one over the previous:

1. the schema defaults below (the values of the paper, Abdullah et al. 2013);
2. the scenario: a preset shipped in ``pantors/presets`` (``paper2013``), a user's TOML
   file, or a mapping;
3. the control given to :func:`pantors.run_case`;
4. overrides by dotted name (``{"solver.dt": 5e-5}``), and the speed.

``wire``, ``body_vibration`` and ``control`` are *tagged* sections: their ``kind`` selects
which other keys are allowed. A layer that changes the kind starts the section afresh (the
keys of the previous kind are dropped), so ``{"body_vibration.kind": "none"}`` works on
any scenario.

A field may itself be a table (the catenary's ``[wire.contact_wire]`` and
``[wire.messenger]``): its keys are validated like a section's, layers merge into it key by
key, and an override names a key in it with three parts (``wire.contact_wire.tension``).

Every field is validated here, before the core sees it; the message of the
:class:`~pantors.errors.ConfigError` names the dotted field, the value, the valid range
and where the value came from. The compiled core validates again (defence in depth).
Optional values that are absent (``x_end``, ``duration``, ``control.saturation``, ...)
are omitted from the resolved configuration and from its JSON, never sent as null.
"""

from __future__ import annotations

import functools
import itertools
import json
import math
import numbers
import os
import re
import sys
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from . import _native
from .errors import ConfigError, ScenarioFileError, UnknownControlError, UnknownKeyError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python 3.10 only
    import tomli as tomllib

__all__ = [
    "MAX_SCENARIO_BYTES",
    "MAX_SCENARIO_NESTING",
    "Field",
    "Schema",
    "check_control_table",
    "describe_schema",
    "line_length",
    "list_scenarios",
    "overrides_from_kwargs",
    "parse_assignment",
    "read_toml",
    "resolve_config",
    "schema",
    "supercritical_message",
    "to_json",
    "to_toml",
    "unknown_control",
    "validate_config",
    "wave_speed",
]

Config = dict[str, Any]

# --------------------------------------------------------------------------------------
# Schema
# --------------------------------------------------------------------------------------

_NO_DEFAULT: Any = object()  # optional: absent values are left out
_REQUIRED: Any = object()  # no default: the value must be given


@dataclass(frozen=True)
class Field:
    """One configuration field: its type, default, valid range, unit and meaning.

    ``kind`` is one of ``"float"``, ``"int"``, ``"bool"``, ``"str"``, ``"floats"`` (a
    list of numbers), ``"matrix"`` (a list of lists of numbers) or ``"table"`` (a nested
    table whose keys are the fields in ``fields``). Numeric bounds apply to every element
    of a list. A field without a default is optional: when absent it is left out of the
    resolved configuration.
    """

    kind: str
    default: Any = _NO_DEFAULT
    low: float | None = None
    low_open: bool = False
    high: float | None = None
    high_open: bool = False
    choices: tuple[str, ...] = ()
    min_len: int = 0
    unit: str = ""
    doc: str = ""
    fields: Mapping[str, Field] | None = None

    @property
    def optional(self) -> bool:
        """True when the field may be absent (it has no default)."""
        return self.default is _NO_DEFAULT

    def range_text(self) -> str:
        """The numeric range in words, e.g. ``"> 0"`` or ``"in [0, 1]"``."""
        if self.low is not None and self.high is not None:
            left = "(" if self.low_open else "["
            right = ")" if self.high_open else "]"
            return f"in {left}{_fmt(self.low)}, {_fmt(self.high)}{right}"
        if self.low is not None:
            return f"{'>' if self.low_open else '>='} {_fmt(self.low)}"
        if self.high is not None:
            return f"{'<' if self.high_open else '<='} {_fmt(self.high)}"
        return ""

    def expected(self) -> str:
        """What a valid value looks like, in words (used in error messages)."""
        rng = self.range_text()
        unit = f" ({self.unit})" if self.unit else ""
        if self.kind == "float":
            return f"a finite number {rng}".rstrip() + unit
        if self.kind == "int":
            if self.high is None:
                rng = f"in [{_fmt(self.low or 0)}, 2^64 - 1]"
            return f"an integer {rng}".rstrip()
        if self.kind == "bool":
            return "true or false"
        if self.kind == "str":
            return "one of " + ", ".join(repr(c) for c in self.choices)
        if self.kind == "floats":
            each = f", each {rng}" if rng else ""
            return f"a list of at least {self.min_len} finite numbers{each}{unit}"
        if self.kind == "matrix":
            return f"a list of rows of finite numbers{unit}"
        if self.kind == "table":
            return f"a table with the keys {_valid_keys_text(self.fields or {})}"
        raise AssertionError(self.kind)  # pragma: no cover


@dataclass(frozen=True)
class TaggedSection:
    """A section whose ``kind`` selects its other fields."""

    default_kind: str
    kinds: dict[str, dict[str, Field]]

    def kind_field(self) -> Field:
        return Field("str", self.default_kind, choices=tuple(self.kinds), doc="selects the form")


def _field(spec: Mapping[str, Any]) -> Field:
    """A :class:`Field` from the core's description of it (``_core.schema_json``)."""
    if spec.get("required"):
        default: Any = _REQUIRED
    elif "default" in spec:
        default = spec["default"]
    else:
        default = _NO_DEFAULT
    fields = None
    if spec["kind"] == "table":
        fields = {k: _field(v) for k, v in spec["fields"].items()}
    return Field(
        spec["kind"],
        default,
        low=spec["low"],
        low_open=spec["low_open"],
        high=spec["high"],
        high_open=spec["high_open"],
        choices=tuple(spec["choices"]),
        min_len=spec["min_len"],
        unit=spec["unit"],
        doc=spec["doc"],
        fields=fields,
    )


@dataclass(frozen=True)
class Schema:
    """The configuration schema as the compiled core describes it (one source of truth:
    the Rust configuration types, ``ancf::schema``): every field's kind, default, valid
    range, unit and meaning, and the limits of the rules between fields."""

    top: dict[str, Field]
    plain: dict[str, dict[str, Field]]
    tagged: dict[str, TaggedSection]
    sections: tuple[str, ...]
    limits: dict[str, Any]
    controller_inputs: tuple[str, ...]
    presets: tuple[str, ...]


@functools.cache
def schema() -> Schema:
    """The schema, read once from the core (:class:`~pantors.errors.CoreUnavailableError`
    without the compiled extension)."""
    doc = json.loads(_native.core("schema_json").schema_json())
    plain: dict[str, dict[str, Field]] = {}
    tagged: dict[str, TaggedSection] = {}
    for name, sec in doc["sections"].items():
        if sec["tagged"]:
            kinds = {k: {n: _field(f) for n, f in fs.items()} for k, fs in sec["kinds"].items()}
            tagged[name] = TaggedSection(sec["default_kind"], kinds)
        else:
            plain[name] = {n: _field(f) for n, f in sec["fields"].items()}
    return Schema(
        top={n: _field(f) for n, f in doc["top"].items()},
        plain=plain,
        tagged=tagged,
        sections=tuple(doc["order"]),
        limits=dict(doc["limits"]),
        controller_inputs=tuple(doc["controller_inputs"]),
        presets=tuple(doc["presets"]),
    )


def _lim(name: str) -> Any:
    return schema().limits[name]


class _Limits:
    """``_L.MAX_STEPS``: a limit of the core's rules between fields (``schema().limits``)."""

    def __getattr__(self, name: str) -> Any:
        try:
            return _lim(name)
        except KeyError:
            raise AttributeError(name) from None


_L = _Limits()


def _psd_default(key: str) -> tuple[float, ...]:
    return tuple(schema().tagged["body_vibration"].kinds["psd"][key].default)


#: Module attributes computed from the core's schema on first use (PEP 562), so that
#: ``import pantors.config`` works without the compiled extension.
_DERIVED: dict[str, Any] = {
    "TOP": lambda: schema().top,
    "PLAIN_SECTIONS": lambda: schema().plain,
    "TAGGED_SECTIONS": lambda: schema().tagged,
    "SECTIONS": lambda: schema().sections,
    "WIRE_KINDS": lambda: tuple(schema().tagged["wire"].kinds),
    "BODY_VIBRATION_KINDS": lambda: tuple(schema().tagged["body_vibration"].kinds),
    "CONTROL_KINDS": lambda: tuple(schema().tagged["control"].kinds),
    "CONTROLLER_INPUTS": lambda: schema().controller_inputs,
    "PSD_QUANTITIES": lambda: schema().tagged["body_vibration"].kinds["psd"]["quantity"].choices,
    "PAPER2013_BODY_PSD_FREQUENCIES": lambda: _psd_default("frequencies"),
    "PAPER2013_BODY_PSD": lambda: _psd_default("psd"),
    "NET_UPLIFT": lambda: tuple(_lim("NET_UPLIFT")),
    **{
        name: (lambda name=name: _lim(name))
        for name in (
            "MAX_PSD_POINTS",
            "MAX_PSD_LINES",
            "MAX_PSD_SAMPLES",
            "MAX_PSD_WORK",
            "MAX_PSD_FREQUENCY",
            "MAX_CONTROLLER_ORDER",
            "MAX_MASSES",
            "MAX_STEPS",
            "MAX_PANTOGRAPHS",
            "MIN_PANTOGRAPH_SPACING",
        )
    },
}


def __getattr__(name: str) -> Any:
    if name in _DERIVED:
        return _DERIVED[name]()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


#: Keys that :func:`pantors.run_case` accepts as a string ``control``.
CONTROL_NAMES: tuple[str, ...] = ("none", "vc")


def _fmt(x: float) -> str:
    return f"{x:g}"


def _value_text(value: Any) -> str:
    try:
        if isinstance(value, np.ndarray):
            value = value.tolist() if value.size <= 1000 else value
        if isinstance(value, int) and not isinstance(value, bool) and value.bit_length() > 200:
            # repr of a huge integer is slow and unreadable; give its magnitude.
            return f"{'-' if value < 0 else ''}an integer of {len(str(abs(value)))} digits"
        text = repr(value)
    except (RecursionError, ValueError):
        # A deeply nested list, or an integer too long for str() (Python's digit limit).
        text = f"<{type(value).__name__} that cannot be shown>"
    return text if len(text) <= 80 else text[:77] + "..."


def _type_name(value: Any) -> str:
    if value is None:
        return "None"
    if isinstance(value, (bool, np.bool_)):
        return "a bool"
    if isinstance(value, numbers.Integral):
        return "an integer"
    if isinstance(value, numbers.Real):
        return "a number"
    if isinstance(value, str):
        return "a string"
    if isinstance(value, Mapping):
        return "a table"
    if isinstance(value, (list, tuple, np.ndarray)):
        return "a list"
    return f"a {type(value).__name__}"


# --------------------------------------------------------------------------------------
# Value checks
# --------------------------------------------------------------------------------------


def _fail(
    name: str,
    value: Any,
    expected: str,
    source: str | None,
    cls: type = ConfigError,
    *,
    wrong_type: bool = False,
    got: str = "",
):
    where = f" (set {source})" if source else ""
    text = _value_text(value)
    got = f", got {got or _type_name(value)}" if wrong_type or got else ""
    return cls(f"{name} = {text} is invalid: expected {expected}{got}{where}", name, text, expected)


def _is_real(value: Any) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


def _real(value: Any) -> float | None:
    """``value`` as a finite float, or None when it is not a real number or not finite.

    A huge integer (``10**400``) is an out-of-range value here, not an OverflowError.
    """
    if not _is_real(value):
        return None
    try:
        x = float(value)
    except (OverflowError, ValueError, TypeError):
        return None
    return x if math.isfinite(x) else None


#: The core's integers are unsigned 64-bit: the bound of an int field without a high one.
INT_MAX = 2**64 - 1


def _in_range(field: Field, x: float) -> bool:
    if field.low is not None and (x <= field.low if field.low_open else x < field.low):
        return False
    return not (field.high is not None and (x >= field.high if field.high_open else x > field.high))


def _check_value(name: str, field: Field, value: Any, source: str | None) -> Any:
    """Validate one value against its field; return it as plain Python data."""
    # Types first (the message says what was given), then values.
    bad = _fail(name, value, field.expected(), source)
    bad_type = _fail(name, value, field.expected(), source, wrong_type=True)
    kind = field.kind
    if kind == "float":
        if not _is_real(value):
            raise bad_type
        x = _real(value)
        if x is None or not _in_range(field, x):
            raise bad
        return x
    if kind == "int":
        if not isinstance(value, numbers.Integral) or isinstance(value, (bool, np.bool_)):
            raise bad_type
        i = int(value)
        if not _in_range(field, i) or (field.high is None and i > INT_MAX):
            raise bad
        return i
    if kind == "bool":
        if not isinstance(value, (bool, np.bool_)):
            raise bad_type
        return bool(value)
    if kind == "str":
        if not isinstance(value, str):
            raise bad_type
        if value not in field.choices:
            raise bad
        return value
    if kind == "floats":
        items = _as_list(value)
        if items is None:
            raise bad_type
        odd = [x for x in items if not _is_real(x)]
        if odd:
            got = f"a list with {_type_name(odd[0])} {_value_text(odd[0])}"
            raise _fail(name, value, field.expected(), source, got=got)
        if len(items) < field.min_len:
            raise bad
        out = []
        for x in items:
            f = _real(x)
            if f is None or not _in_range(field, f):
                raise bad
            out.append(f)
        return out
    if kind == "matrix":
        rows = _as_list(value)
        if rows is None:
            raise bad_type
        matrix = []
        for row in rows:
            items = _as_list(row)
            if items is None:
                got = f"a row that is {_type_name(row)} {_value_text(row)}"
                raise _fail(name, value, field.expected(), source, got=got)
            odd = [x for x in items if not _is_real(x)]
            if odd:
                got = f"a row with {_type_name(odd[0])} {_value_text(odd[0])}"
                raise _fail(name, value, field.expected(), source, got=got)
            floats = [_real(x) for x in items]
            if any(f is None for f in floats):
                raise bad
            matrix.append([float(f) for f in floats if f is not None])
        return matrix
    raise AssertionError(kind)  # pragma: no cover


def _as_list(value: Any) -> list[Any] | None:
    if isinstance(value, np.ndarray):
        return value.tolist() if value.ndim >= 1 else None
    if isinstance(value, (list, tuple)):
        return list(value)
    return None


# --------------------------------------------------------------------------------------
# Layers
# --------------------------------------------------------------------------------------


def _section_fields(section: str, kind: str | None) -> dict[str, Field]:
    if section in schema().plain:
        return schema().plain[section]
    tagged = schema().tagged[section]
    return {"kind": tagged.kind_field(), **tagged.kinds[kind or tagged.default_kind]}


def _valid_keys_text(keys: Iterable[str]) -> str:
    keys = list(keys)
    return ", ".join(keys) if keys else "(none)"


class _Builder:
    """Accumulates layers of explicitly set values, remembering where each came from."""

    def __init__(self) -> None:
        self.raw: Config = {}
        self.sources: dict[str, str] = {}

    def source(self, name: str) -> str | None:
        return self.sources.get(name)

    def apply(self, layer: Mapping[str, Any], source: str) -> None:
        if not isinstance(layer, Mapping):
            raise ConfigError(
                f"a configuration layer must be a mapping, got {type(layer).__name__} ({source})",
                "scenario",
                _value_text(layer),
                "a mapping of sections and keys",
            )
        for key, value in layer.items():
            if not isinstance(key, str):
                raise UnknownKeyError(
                    f"configuration keys must be strings, got {key!r} ({source})",
                    str(key),
                    _value_text(value),
                    "a string key",
                )
            if key in schema().top or key == "trailing":
                self.raw[key] = value
                self.sources[key] = source
            elif key in schema().plain or key in schema().tagged:
                if not isinstance(value, Mapping):
                    raise ConfigError(
                        f"[{key}] must be a table of keys, got {_value_text(value)} ({source})",
                        key,
                        _value_text(value),
                        f"a table with keys {_valid_keys_text(self._keys(key, value))}",
                    )
                self._apply_section(key, value, source)
            else:
                valid = [*schema().top, *schema().sections, "trailing"]
                raise UnknownKeyError(
                    f"unknown configuration key {key!r} ({source}); valid top-level keys "
                    f"and sections: {_valid_keys_text(valid)}",
                    key or repr(key),
                    _value_text(value),
                    f"one of {_valid_keys_text(valid)}",
                )

    def _keys(self, section: str, table: Any) -> list[str]:
        return list(_section_fields(section, None))

    def _apply_section(self, section: str, table: Mapping[str, Any], source: str) -> None:
        current: dict[str, Any] = self.raw.setdefault(section, {})
        kind: str | None = None
        if section in schema().tagged:
            tagged = schema().tagged[section]
            base_kind = current.get("kind", tagged.default_kind)
            kind = table.get("kind", base_kind)
            if not isinstance(kind, str) or kind not in tagged.kinds:
                if section == "control":
                    raise unknown_control(kind, name="control.kind")
                raise _fail(f"{section}.kind", kind, tagged.kind_field().expected(), source)
            if kind != base_kind:
                # A new kind starts the section afresh: the old kind's keys do not apply.
                current.clear()
                for name in [n for n in self.sources if n.startswith(section + ".")]:
                    del self.sources[name]
        fields = _section_fields(section, kind)
        for key, value in table.items():
            name = f"{section}.{key}"
            if key not in fields:
                what = f" of kind {kind!r}" if kind is not None else ""
                raise UnknownKeyError(
                    f"unknown key {name!r} ({source}); valid keys of [{section}]{what}: "
                    f"{_valid_keys_text(fields)}",
                    name,
                    _value_text(value),
                    f"one of {_valid_keys_text(fields)}",
                )
            if fields[key].kind == "table" and isinstance(value, Mapping):
                self._apply_table(name, fields[key], current, key, value, source)
                continue
            current[key] = value
            self.sources[name] = source

    def _apply_table(
        self,
        name: str,
        field: Field,
        current: dict[str, Any],
        key: str,
        table: Mapping[str, Any],
        source: str,
    ) -> None:
        """Merge a nested table key by key into ``current[key]``."""
        sub_fields = field.fields or {}
        for sub, value in table.items():
            if sub not in sub_fields:
                raise UnknownKeyError(
                    f"unknown key {f'{name}.{sub}'!r} ({source}); valid keys of [{name}]: "
                    f"{_valid_keys_text(sub_fields)}",
                    f"{name}.{sub}",
                    _value_text(value),
                    f"one of {_valid_keys_text(sub_fields)}",
                )
        slot = current.get(key)
        if not isinstance(slot, dict):
            slot = current[key] = {}
        for sub, value in table.items():
            slot[sub] = value
            self.sources[f"{name}.{sub}"] = source
        self.sources[name] = source


def _nest(dotted: Mapping[str, Any]) -> Config:
    """Turn ``{"solver.dt": 1e-4, "x_end": 10}`` into a nested layer."""
    nested: Config = {}
    for name, value in dotted.items():
        if not isinstance(name, str) or not name:
            raise UnknownKeyError(
                f"override names must be non-empty strings, got {name!r}",
                str(name) or repr(name),
                _value_text(value),
                "a dotted name such as 'solver.dt'",
            )
        parts = name.split(".")
        if len(parts) == 1:
            head = parts[0]
            if head in nested and isinstance(nested[head], dict) and isinstance(value, Mapping):
                nested[head].update(value)
            else:
                nested[head] = dict(value) if isinstance(value, Mapping) else value
        elif len(parts) == 2:
            section, key = parts
            if section in schema().top:
                raise UnknownKeyError(
                    f"unknown override {name!r}: {section!r} is a value, not a section",
                    name,
                    _value_text(value),
                    "a dotted name 'section.key' or a top-level key",
                )
            slot = nested.setdefault(section, {})
            if not isinstance(slot, dict):
                raise ConfigError(
                    f"override {name!r} conflicts with an override of [{section}] as a whole",
                    name,
                    _value_text(value),
                    "either a whole section or its keys",
                )
            slot[key] = value
        elif len(parts) == 3 and _is_table_field(parts[0], parts[1]):
            section, key, sub = parts
            slot = nested.setdefault(section, {})
            inner = slot.setdefault(key, {}) if isinstance(slot, dict) else None
            if not isinstance(inner, dict):
                raise ConfigError(
                    f"override {name!r} conflicts with an override of "
                    f"[{section}.{key}] or [{section}] as a whole",
                    name,
                    _value_text(value),
                    "either a whole table or its keys",
                )
            inner[sub] = value
        else:
            raise UnknownKeyError(
                f"unknown override {name!r}: names have at most two parts (section.key), "
                "or three for a key of a nested table (wire.contact_wire.tension)",
                name,
                _value_text(value),
                "a dotted name such as 'solver.dt'",
            )
    return nested


def _is_table_field(section: str, key: str) -> bool:
    """True when ``section.key`` is a nested table in some kind of the section."""
    if section in schema().plain:
        candidates = [schema().plain[section]]
    elif section in schema().tagged:
        candidates = list(schema().tagged[section].kinds.values())
    else:
        return False
    return any(key in fields and fields[key].kind == "table" for fields in candidates)


def overrides_from_kwargs(kwargs: Mapping[str, Any]) -> dict[str, Any]:
    """Turn Python keyword names into dotted names: ``solver__dt`` -> ``solver.dt``."""
    return {key.replace("__", "."): value for key, value in kwargs.items()}


def parse_assignment(text: str) -> tuple[str, Any]:
    """Parse a command-line ``name=value`` assignment.

    The value is read as a TOML value (``5e-5``, ``true``, ``[1, 2]``, ``"vc"``); a bare
    word that is not valid TOML is taken as a string, so ``control.kind=vc`` works.
    """
    name, sep, value = text.partition("=")
    name = name.strip()
    if not sep or not name:
        raise ConfigError(
            f"cannot parse override {text!r}: expected name=value, e.g. solver.dt=5e-5",
            "",
            repr(text),
            "name=value",
        )
    value = value.strip()
    try:
        parsed = tomllib.loads(f"v = {value}")["v"]
    except tomllib.TOMLDecodeError:
        parsed = value
    return name, parsed


# --------------------------------------------------------------------------------------
# Scenarios
# --------------------------------------------------------------------------------------


def _presets() -> Any:
    return resources.files("pantors").joinpath("presets")


def list_scenarios() -> list[str]:
    """Names of the presets shipped with pantors (``paper2013``, ...)."""
    return sorted(
        entry.name[: -len(".toml")]
        for entry in _presets().iterdir()
        if entry.name.endswith(".toml")
    )


#: Largest scenario file read, bytes (a long measured body-vibration record fits).
MAX_SCENARIO_BYTES = 64 * 2**20
#: Deepest nesting of arrays and inline tables in a scenario file.
MAX_SCENARIO_NESTING = 32


def read_toml(path: str | os.PathLike[str]) -> Config:
    """Read a TOML scenario file (UTF-8, with or without a byte-order mark).

    At most :data:`MAX_SCENARIO_BYTES` are read (so ``/dev/zero`` is refused, not read
    until memory runs out) and arrays or inline tables may nest at most
    :data:`MAX_SCENARIO_NESTING` deep.

    Raises:
        ScenarioFileError: on any problem (missing, unreadable, too large, not UTF-8, not
            valid TOML, nested too deep), naming the file and, where known, the line.
    """
    path = Path(path)
    label = str(path)
    try:
        with path.open("rb") as handle:
            data = handle.read(MAX_SCENARIO_BYTES + 1)
    except OSError as exc:
        raise ScenarioFileError(
            f"cannot read scenario file {label!r}: {exc.strerror or exc}",
            label,
            "a readable TOML file",
        ) from exc
    if len(data) > MAX_SCENARIO_BYTES:
        raise ScenarioFileError(
            f"scenario file {label!r} is larger than {MAX_SCENARIO_BYTES:,} bytes "
            "(the limit of a scenario file)",
            label,
            f"a TOML file of at most {MAX_SCENARIO_BYTES:,} bytes",
        )
    if data.startswith(b"\xef\xbb\xbf"):
        data = data[3:]  # a UTF-8 byte-order mark, as some editors write it
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data[: exc.start].count(b"\n") + 1
        raise ScenarioFileError(
            f"scenario file {label!r}, line {line}: not UTF-8 text (byte "
            f"0x{data[exc.start]:02x} at offset {exc.start}); save the file as UTF-8",
            label,
            "a UTF-8 TOML file",
            line,
        ) from None
    return _parse_toml(text, label)


_TOML_LINE = re.compile(r"\(at line (\d+)")


def _nesting_line(text: str, limit: int) -> int:
    """The line where arrays or inline tables first nest deeper than ``limit``; 0: never.

    A light scan of the TOML text: strings and comments are skipped, table headers
    (``[a]``, ``[[a]]``) count as nesting too, which is harmless at this limit.
    """
    depth, line, i, n = 0, 1, 0, len(text)
    while i < n:
        ch = text[i]
        if ch == "\n":
            line += 1
        elif ch == "#":
            end = text.find("\n", i)
            i = n if end < 0 else end
            continue
        elif ch in "\"'":
            quote = text[i : i + 3] if text[i : i + 3] in ('"""', "'''") else ch
            j = i + len(quote)
            while j < n:
                if ch == '"' and text[j] == "\\":
                    j += 2
                    continue
                if text.startswith(quote, j):
                    break
                if text[j] == "\n":
                    if len(quote) == 1:
                        break  # an unclosed one-line string: let the parser report it
                    line += 1
                j += 1
            i = j + len(quote)
            continue
        elif ch in "[{":
            depth += 1
            if depth > limit:
                return line
        elif ch in "]}":
            depth = max(depth - 1, 0)
        i += 1
    return 0


def _parse_toml(text: str, label: str) -> Config:
    deep = _nesting_line(text, MAX_SCENARIO_NESTING)
    if deep:
        raise ScenarioFileError(
            f"scenario file {label!r}, line {deep}: arrays or tables nested more than "
            f"{MAX_SCENARIO_NESTING} deep",
            label,
            f"a TOML file nested at most {MAX_SCENARIO_NESTING} deep",
            deep,
        )
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        match = _TOML_LINE.search(str(exc))
        line = int(match.group(1)) if match else int(getattr(exc, "lineno", 0) or 0)
        where = f", line {line}" if line else ""
        raise ScenarioFileError(
            f"scenario file {label!r}{where} is not valid TOML: {exc}",
            label,
            "a valid TOML file",
            line,
        ) from exc
    except (RecursionError, MemoryError) as exc:  # pragma: no cover - the scan stops these
        raise ScenarioFileError(
            f"scenario file {label!r} is nested too deeply or too large to parse",
            label,
            "a valid TOML file",
        ) from exc


def _load_scenario(scenario: Any) -> tuple[Config, str]:
    """Return the scenario's layer and a label saying where it came from."""
    if scenario is None:
        return {}, "by default"
    if isinstance(scenario, Mapping):
        return dict(scenario), "in the scenario mapping"
    if isinstance(scenario, (str, os.PathLike)):
        text = os.fspath(scenario)
        presets = list_scenarios()
        if isinstance(scenario, str) and text in presets:
            body = _presets().joinpath(f"{text}.toml").read_text(encoding="utf-8")
            return _parse_toml(body, f"preset {text}"), f"in preset {text!r}"
        path = Path(text)
        looks_like_path = isinstance(scenario, os.PathLike) or path.suffix or os.sep in text
        if not looks_like_path and not path.exists():
            raise ScenarioFileError(
                f"unknown scenario {text!r}: not a preset ({', '.join(presets)}) "
                "and not an existing file",
                text,
                f"a preset name ({', '.join(presets)}) or the path of a TOML file",
            )
        return read_toml(path), f"in {str(path)!r}"
    raise ScenarioFileError(
        f"scenario must be a preset name, a path or a mapping, got {type(scenario).__name__}",
        _value_text(scenario),
        "a preset name, a path or a mapping",
    )


# --------------------------------------------------------------------------------------
# Resolution and validation
# --------------------------------------------------------------------------------------


def resolve_config(
    scenario: str | os.PathLike[str] | Mapping[str, Any] | None = "paper2013",
    *,
    speed_kmh: float | None = None,
    control: Mapping[str, Any] | None = None,
    overrides: Mapping[str, Any] | None = None,
) -> Config:
    """Resolve and validate a complete configuration.

    Args:
        scenario: a preset name (see :func:`list_scenarios`), the path of a TOML file,
            a mapping with the same layout, or None for the schema defaults alone.
        speed_kmh: the train speed, km/h (applied last; None keeps the scenario's).
        control: a ``[control]`` table (``{"kind": "vc", ...}``), applied over the
            scenario's.
        overrides: values by dotted name (``{"solver.dt": 5e-5}``); a section name maps
            to a table (``{"body_vibration": {"kind": "none"}}``).

    Returns:
        The resolved configuration: every field present (defaults filled in) except
        absent optional ones, in plain Python types.

    Raises:
        ConfigError: (or a subclass) naming the first invalid field.
    """
    builder = _Builder()
    layer, label = _load_scenario(scenario)
    builder.apply(layer, label)
    if control is not None:
        builder.apply({"control": control}, "by the control argument")
    if overrides:
        if speed_kmh is not None and "speed_kmh" in overrides:
            raise ConfigError(
                "speed_kmh is given both as the speed argument and as an override",
                "speed_kmh",
                _value_text(overrides["speed_kmh"]),
                "the speed as the first argument only",
            )
        builder.apply(_nest(overrides), "by override")
    if speed_kmh is not None:
        builder.apply({"speed_kmh": speed_kmh}, "as the speed argument")
    return _validate(builder)


def validate_config(config: Mapping[str, Any]) -> Config:
    """Validate a (possibly partial) configuration mapping over the schema defaults."""
    builder = _Builder()
    builder.apply(config, "in the configuration")
    return _validate(builder)


def _validate(builder: _Builder) -> Config:
    raw = builder.raw
    out: Config = {}
    for key, field in schema().top.items():
        if key in raw:
            if key == "speed_kmh":
                out[key] = _check_speed(raw[key], builder.source(key))
            else:
                out[key] = _check_value(key, field, raw[key], builder.source(key))
        elif not field.optional:
            out[key] = field.default
    for section in schema().sections:
        table = raw.get(section, {})
        kind = None
        if section in schema().tagged:
            kind = table.get("kind", schema().tagged[section].default_kind)
        out[section] = _check_fields(
            section, _section_fields(section, kind), table, builder, f"{section}.kind = {kind!r}"
        )
    if "trailing" in raw:
        out["trailing"] = _check_trailing(raw["trailing"], builder, out)
    _cross_checks(out, builder)
    return out


_TRAILING_KEYS = ("distance", "pantograph", "control", "body_vibration")


def _check_trailing(value: Any, builder: _Builder, cfg: Config) -> list[dict[str, Any]]:
    """Validate the further pantographs: a list of tables ``{distance, pantograph?,
    control?, body_vibration?}``; a left-out section takes the first pantograph's."""
    src = builder.source("trailing")
    items = _as_list(value)
    if items is None:
        raise _fail("trailing", value, "a list of tables {distance, pantograph?, ...}", src)
    if len(items) > _L.MAX_PANTOGRAPHS - 1:
        raise _fail(
            "trailing",
            f"{len(items)} trailing pantographs",
            f"at most {_L.MAX_PANTOGRAPHS - 1} trailing pantographs ({_L.MAX_PANTOGRAPHS} in all: "
            "every pantograph couples to the whole contact wire)",
            src,
        )
    out: list[dict[str, Any]] = []
    x_start = cfg.get("x_start", 0.0)
    for i, item in enumerate(items):
        name = f"trailing[{i}]"
        if not isinstance(item, Mapping):
            raise _fail(name, item, "a table {distance, pantograph?, control?, ...}", src)
        unknown = [k for k in item if k not in _TRAILING_KEYS]
        if unknown:
            raise UnknownKeyError(
                f"unknown key {unknown[0]!r} in {name} ({src}); valid keys: "
                f"{_valid_keys_text(_TRAILING_KEYS)}",
                f"{name}.{unknown[0]}",
                _value_text(item[unknown[0]]),
                f"one of {_valid_keys_text(_TRAILING_KEYS)}",
            )
        distance = _real(item.get("distance"))
        if distance is None or not 0.0 < distance <= x_start:
            raise _fail(
                f"{name}.distance",
                item.get("distance"),
                f"a number in (0, x_start = {x_start:g}] (m): every pantograph must be on the "
                "line from the start",
                src,
            )
        entry: dict[str, Any] = {"distance": float(distance)}
        for section in ("pantograph", "control", "body_vibration"):
            if section not in item:
                continue
            table = item[section]
            if not isinstance(table, Mapping):
                raise _fail(f"{name}.{section}", table, "a table", src)
            kind = None
            if section in schema().tagged:
                kind = table.get("kind", schema().tagged[section].default_kind)
            entry[section] = _check_fields(
                f"{name}.{section}",
                _section_fields(section, kind),
                table,
                builder,
                f"{name}.{section}.kind = {kind!r}",
            )
        out.append(entry)
    placed = sorted((entry["distance"], i) for i, entry in enumerate(out))
    for (d0, j), (d1, i) in itertools.pairwise([(0.0, -1), *placed]):
        if d1 - d0 < _L.MIN_PANTOGRAPH_SPACING:
            other = "the first pantograph" if j < 0 else f"trailing[{j}] at {d0:g} m"
            raise _fail(
                f"trailing[{i}].distance",
                d1,
                f"at least {_L.MIN_PANTOGRAPH_SPACING:g} m from every other pantograph "
                f"({d1 - d0:g} m from {other})",
                src,
            )
    return out


def _check_fields(
    prefix: str,
    fields: Mapping[str, Field],
    table: Mapping[str, Any],
    builder: _Builder,
    when: str,
) -> dict[str, Any]:
    """Validate the keys of a section (or of a nested table) and fill in the defaults."""
    resolved: dict[str, Any] = {}
    for key, field in fields.items():
        name = f"{prefix}.{key}"
        if key in table:
            value = table[key]
            if field.kind == "table":
                if not isinstance(value, Mapping):
                    raise _fail(name, value, field.expected(), builder.source(name))
                resolved[key] = _check_fields(name, field.fields or {}, value, builder, when)
            else:
                resolved[key] = _check_value(name, field, value, builder.source(name))
        elif field.kind == "table":
            resolved[key] = _check_fields(name, field.fields or {}, {}, builder, when)
        elif field.default is _REQUIRED:
            raise ConfigError(
                f"{name} is required when {when}: expected {field.expected()}",
                name,
                "absent",
                field.expected(),
            )
        elif not field.optional:
            resolved[key] = _copy(field.default)
    return resolved


def _copy(value: Any) -> Any:
    if isinstance(value, list):
        return [_copy(v) for v in value]
    if isinstance(value, dict):
        return {k: _copy(v) for k, v in value.items()}
    return value


def _check_speed(value: Any, source: str | None) -> float:
    expected = "a finite number in [0, 1000] (km/h); 0 is a stationary run and needs duration"
    if not _is_real(value):
        raise _fail("speed_kmh", value, expected, source, wrong_type=True)
    x = _real(value)
    if x is None or not (0.0 <= x <= 1000.0):  # NaN and 10**400 fail too
        raise _fail("speed_kmh", value, expected, source)
    return x


def line_length(config: Mapping[str, Any]) -> float:
    """Length of the line, m: n_spans * span_length (trolley, catenary) or length (rigid,
    free)."""
    wire = config["wire"]
    if wire.get("kind", "trolley") in ("rigid", "free"):
        return float(wire["length"])
    return float(wire["n_spans"]) * float(wire["span_length"])


def wave_speed(config: Mapping[str, Any]) -> float:
    """Transverse wave speed of the contact wire, sqrt(T / (rho * A)), m/s.

    For a catenary, that of its contact wire alone, sqrt(T / m') with m' its mass per
    length (the droppers and the messenger lower the speed of the coupled waves a little).
    Infinite for a rigid track or no line (nothing to outrun).
    """
    wire = config["wire"]
    if wire.get("kind", "trolley") in ("rigid", "free"):
        return math.inf
    if wire.get("kind") == "catenary":
        cw = wire["contact_wire"]
        return math.sqrt(float(cw["tension"]) / float(cw["mass_per_length"]))
    area = math.pi * float(wire["diameter"]) ** 2 / 4.0
    return math.sqrt(float(wire["tension"]) / (float(wire["density"]) * area))


def supercritical_message(config: Mapping[str, Any]) -> str | None:
    """A warning text when the speed exceeds the wave speed, else None."""
    c = wave_speed(config)
    v = float(config["speed_kmh"]) / 3.6
    if v <= c:
        return None
    return (
        f"supercritical speed: {config['speed_kmh']:g} km/h is above the wire's wave speed "
        f"sqrt(T/(rho*A)) = {c:.1f} m/s = {c * 3.6:.1f} km/h, so the pantograph outruns the "
        "waves it excites in the wire"
    )


def _latest(builder: _Builder, names: Sequence[str]) -> str:
    """Of fields that together break a rule, the one set by the latest layer (the first
    of ``names`` on a tie): the one the user most likely just changed."""

    def rank(name: str) -> int:
        source = builder.source(name)
        if source is None:
            return 0
        if "override" in source or "speed argument" in source:
            return 3
        if "control argument" in source:
            return 2
        return 1

    return max(names, key=lambda n: (rank(n), -names.index(n)))


def _check_trolley(wire: Mapping[str, Any], builder: _Builder) -> None:
    """The core's rule T < EA / 2 (EA = E pi d^2 / 4), named by the field set last."""
    tension, e, d = wire["tension"], wire["youngs_modulus"], wire["diameter"]
    ea = e * math.pi * d * d / 4.0
    if tension < 0.5 * ea:
        return
    name = _latest(builder, ["wire.tension", "wire.diameter", "wire.youngs_modulus"])
    rule = (
        f"the tension must stay below half the axial stiffness EA = E pi d^2 / 4 "
        f"(wire.tension = {tension:g} N, wire.youngs_modulus = {e:g} Pa, "
        f"wire.diameter = {d:g} m give EA = {ea:.4g} N)"
    )
    if name == "wire.tension":
        value, expected = tension, f"a finite number in (0, {0.5 * ea:.6g}) (N): {rule}"
    elif name == "wire.diameter":
        d_min = math.sqrt(8.0 * tension / (math.pi * e))
        value, expected = d, f"a finite number in ({d_min:.6g}, 1) (m): {rule}"
    else:
        e_min = 8.0 * tension / (math.pi * d * d)
        value, expected = e, f"a finite number > {e_min:.6g} (Pa): {rule}"
    raise _fail(name, value, expected, builder.source(name))


def _cross_checks(cfg: Config, builder: _Builder) -> None:
    src = builder.source
    length = line_length(cfg)
    wire = cfg["wire"]
    if wire["kind"] == "trolley":
        _check_trolley(wire, builder)
    if wire["kind"] in ("trolley", "catenary") and wire["element_length"] > wire["span_length"]:
        raise _fail(
            "wire.element_length",
            wire["element_length"],
            f"a finite number in (0, {wire['span_length']:g}] (m): at most wire.span_length",
            src("wire.element_length"),
        )
    if wire["kind"] == "catenary":
        _check_catenary(wire, src)
    if cfg["speed_kmh"] == 0.0 and "duration" not in cfg:
        raise ConfigError(
            "duration is required when speed_kmh = 0 (a stationary run): set duration, "
            "the simulated time in s, to a finite number > 0",
            "duration",
            "absent",
            "a finite number > 0 (s), required when speed_kmh = 0",
        )
    if cfg["x_start"] >= length:
        raise _fail(
            "x_start",
            cfg["x_start"],
            f"a finite number in [0, {length:g}) (m): the line is {length:g} m long",
            src("x_start"),
        )
    if "x_end" in cfg and not (cfg["x_start"] < cfg["x_end"] <= length * (1 + 1e-12)):
        raise _fail(
            "x_end",
            cfg["x_end"],
            f"a finite number in ({cfg['x_start']:g}, {length:g}] (m): after x_start and "
            "within the line",
            src("x_end"),
        )
    speed = cfg["speed_kmh"] / 3.6
    if speed > 0 and "duration" in cfg and cfg["x_start"] + speed * cfg["duration"] > length + 1e-9:
        limit = (length - cfg["x_start"]) / speed
        raise _fail(
            "duration",
            cfg["duration"],
            f"a finite number <= {limit:.6g} (s), so that the contact point stays on the "
            f"{length:g} m line",
            src("duration"),
        )
    panto = cfg["pantograph"]
    n = len(panto["masses"])
    if n > _L.MAX_MASSES:
        raise _fail(
            "pantograph.masses",
            panto["masses"],
            f"1 to {_L.MAX_MASSES} masses",
            src("pantograph.masses"),
        )
    for key in ("stiffnesses", "dampings"):
        if len(panto[key]) != n:
            name = f"pantograph.{key}"
            raise _fail(
                name,
                panto[key],
                f"{n} values, one per mass (pantograph.masses has {n})",
                src(name),
            )
    if cfg["wire"].get("kind", "trolley") != "free":
        pantographs = [("pantograph", panto)] + [
            (f"trailing[{i}].pantograph", t["pantograph"])
            for i, t in enumerate(cfg.get("trailing", []))
            if "pantograph" in t
        ]
        for prefix, table in pantographs:
            uplift = table["static_force"] + table["aero_coefficient"] * speed * speed
            if not _L.NET_UPLIFT[0] <= uplift <= _L.NET_UPLIFT[1]:
                name = f"{prefix}.static_force"
                raise _fail(
                    name,
                    table["static_force"],
                    f"a net static uplift static_force + aero_coefficient*v^2 in "
                    f"[{_L.NET_UPLIFT[0]:g}, {_L.NET_UPLIFT[1]:g}] N (here {uplift:.6g} N at "
                    f"{cfg['speed_kmh']:g} km/h): the pantograph must press on the line",
                    src(name),
                )
    solver, output = cfg["solver"], cfg["output"]
    if output["interval"] < solver["dt"] * (1 - 1e-12):
        if _latest(builder, ["output.interval", "solver.dt"]) == "solver.dt":
            raise _fail(
                "solver.dt",
                solver["dt"],
                f"a finite number in (0, {output['interval']:g}] (s): at most "
                f"output.interval = {output['interval']:g} s, the output sampling interval",
                src("solver.dt"),
            )
        raise _fail(
            "output.interval",
            output["interval"],
            f"a finite number >= solver.dt = {solver['dt']:g} (s)",
            src("output.interval"),
        )
    if "duration" in cfg:
        simulated = cfg["duration"]
    elif cfg["speed_kmh"] > 0:  # as the core decides (a subnormal speed is 0 m/s)
        distance = cfg.get("x_end", length) - cfg["x_start"]
        simulated = distance / speed if speed > 0 else math.inf
    else:
        simulated = 0.0
    if simulated / solver["dt"] > _L.MAX_STEPS:
        raise _fail(
            "solver.dt",
            solver["dt"],
            f"a step giving at most {_L.MAX_STEPS:g} steps (this run needs "
            f"{simulated / solver['dt']:.3g})",
            src("solver.dt"),
        )
    _check_body_vibration(cfg["body_vibration"], src, simulated)
    _check_control(cfg["control"], solver["dt"], src)


def _check_catenary(wire: Mapping[str, Any], src: Any) -> None:
    span = wire["span_length"]
    positions = wire["dropper_positions"]
    if any(b <= a for a, b in itertools.pairwise(positions)) or positions[-1] >= span:
        raise _fail(
            "wire.dropper_positions",
            positions,
            f"strictly increasing positions in (0, {span:g}) (m): inside the span "
            "(wire.span_length), measured from its start",
            src("wire.dropper_positions"),
        )
    for which in ("contact_wire", "messenger"):
        table = wire[which]
        if table["tension"] >= 0.5 * table["axial_stiffness"]:
            name = f"wire.{which}.tension"
            raise _fail(
                name,
                table["tension"],
                f"a finite number in (0, {0.5 * table['axial_stiffness']:g}) (N): well below "
                f"the axial stiffness wire.{which}.axial_stiffness",
                src(name),
            )
    if wire["presag"] >= wire["encumbrance"]:
        raise _fail(
            "wire.presag",
            wire["presag"],
            f"a finite number in [0, {wire['encumbrance']:g}) (m): below wire.encumbrance",
            src("wire.presag"),
        )


def _check_series(section: str, table: Mapping[str, Any], src: Any) -> None:
    times, values = table["times"], table["values"]
    if any(b <= a for a, b in itertools.pairwise(times)):
        raise _fail(
            f"{section}.times",
            times,
            "strictly increasing sample times (s)",
            src(f"{section}.times"),
        )
    if len(values) != len(times):
        raise _fail(
            f"{section}.values",
            values,
            f"{len(times)} values, one per sample time ({section}.times has {len(times)})",
            src(f"{section}.values"),
        )


def _check_psd(table: Mapping[str, Any], simulated: float, src: Any) -> None:
    """The cross-field checks of a ``psd`` body vibration (as the core's)."""
    freqs, psd = table["frequencies"], table["psd"]
    if len(freqs) > _L.MAX_PSD_POINTS:
        raise _fail(
            "body_vibration.frequencies",
            freqs,
            f"a table of 2 to {_L.MAX_PSD_POINTS} points",
            src("body_vibration.frequencies"),
        )
    if any(b <= a for a, b in itertools.pairwise(freqs)):
        raise _fail(
            "body_vibration.frequencies",
            freqs,
            "strictly increasing frequencies (Hz)",
            src("body_vibration.frequencies"),
        )
    if len(psd) != len(freqs):
        raise _fail(
            "body_vibration.psd",
            psd,
            f"{len(freqs)} values, one per frequency (body_vibration.frequencies has {len(freqs)})",
            src("body_vibration.psd"),
        )
    f_min, f_max, df = table["f_min"], table["f_max"], table["df"]
    if f_max <= f_min:
        raise _fail(
            "body_vibration.f_max",
            f_max,
            f"a finite number in ({f_min:g}, {_L.MAX_PSD_FREQUENCY:g}] (Hz): above "
            "body_vibration.f_min",
            src("body_vibration.f_max"),
        )
    if f_min >= freqs[-1] or f_max <= freqs[0]:
        raise _fail(
            "body_vibration.f_min",
            f_min,
            f"a band [f_min, f_max] = [{f_min:g}, {f_max:g}] Hz that overlaps the table "
            f"[{freqs[0]:g}, {freqs[-1]:g}] Hz",
            src("body_vibration.f_min"),
        )
    lines = max(1, math.ceil((f_max - f_min) / df * (1 - 1e-12)))
    if lines > _L.MAX_PSD_LINES:
        raise _fail(
            "body_vibration.df",
            df,
            f"a finite number >= (f_max - f_min) / {_L.MAX_PSD_LINES} = "
            f"{(f_max - f_min) / _L.MAX_PSD_LINES:g} (Hz)",
            src("body_vibration.df"),
        )
    samples = max(1, math.ceil(simulated * 16.0 * f_max)) + 1
    if samples > _L.MAX_PSD_SAMPLES:
        raise _fail(
            "body_vibration.f_max",
            f_max,
            f"at most {_L.MAX_PSD_SAMPLES / (16.0 * simulated):g} Hz for this {simulated:g} s run "
            f"({_L.MAX_PSD_SAMPLES} samples of 1/(16 f_max))",
            src("body_vibration.f_max"),
        )
    if samples * lines > _L.MAX_PSD_WORK:
        raise _fail(
            "body_vibration.df",
            df,
            f"a coarser bin width: {lines} lines x {samples} samples exceeds {_L.MAX_PSD_WORK:g}",
            src("body_vibration.df"),
        )


def _check_body_vibration(table: Mapping[str, Any], src: Any, simulated: float = 0.0) -> None:
    kind = table["kind"]
    if kind == "psd":
        _check_psd(table, simulated, src)
    if kind == "random_sine" and table["f_max"] < table["f_min"]:
        raise _fail(
            "body_vibration.f_max",
            table["f_max"],
            f"a finite number >= body_vibration.f_min = {table['f_min']:g} (Hz)",
            src("body_vibration.f_max"),
        )
    if kind in ("displacement", "acceleration"):
        _check_series("body_vibration", table, src)
    if kind == "acceleration":
        times = table["times"]
        mean = (times[-1] - times[0]) / (len(times) - 1)
        if any(abs((b - a) - mean) > 1e-3 * mean for a, b in itertools.pairwise(times)):
            raise _fail(
                "body_vibration.times",
                times,
                f"uniformly spaced sample times (every interval within 0.1% of {mean:g} s), "
                "as an accelerometer records them",
                src("body_vibration.times"),
            )
        if table["highpass_hz"] >= 0.5 / mean:
            raise _fail(
                "body_vibration.highpass_hz",
                table["highpass_hz"],
                f"a finite number in (0, {0.5 / mean:g}) (Hz): below the Nyquist frequency "
                "of the record",
                src("body_vibration.highpass_hz"),
            )


def check_control_table(table: Mapping[str, Any], source: str) -> Config:
    """Validate a ``[control]`` table on its own (a controller's constructor uses it).

    Every check of :func:`resolve_config` that needs no other section; the actuator's
    Nyquist limit, which needs ``solver.dt``, is checked when the case is resolved.
    Returns the table in plain Python types.

    Raises:
        ConfigError: naming the first invalid field (``control.num``, ...).
    """
    builder = _Builder()
    builder.apply({"control": table}, source)
    raw = builder.raw["control"]
    kind = raw.get("kind", schema().tagged["control"].default_kind)
    resolved = _check_fields(
        "control", _section_fields("control", kind), raw, builder, f"control.kind = {kind!r}"
    )
    _check_control(resolved, None, builder.source)
    return resolved


def _check_control(table: Mapping[str, Any], dt: float | None, src: Any) -> None:
    kind = table["kind"]
    bandwidth = table.get("actuator_bandwidth_hz")
    if bandwidth is not None and dt is not None and bandwidth >= 0.5 / dt:
        raise _fail(
            "control.actuator_bandwidth_hz",
            bandwidth,
            f"a finite number in (0, {0.5 / dt:g}) (Hz): below the Nyquist frequency "
            f"1/(2 solver.dt)",
            src("control.actuator_bandwidth_hz"),
        )
    if kind == "transfer_function":
        num, den = table["num"], table["den"]
        if den[0] == 0.0:
            raise _fail("control.den", den, "a non-zero leading coefficient", src("control.den"))
        if len(den) - 1 > _L.MAX_CONTROLLER_ORDER:
            raise _fail(
                "control.den",
                den,
                f"at most {_L.MAX_CONTROLLER_ORDER + 1} coefficients (order <= "
                f"{_L.MAX_CONTROLLER_ORDER})",
                src("control.den"),
            )
        if len(num) > len(den):
            raise _fail(
                "control.num",
                num,
                f"at most {len(den)} coefficients (a proper transfer function: the numerator "
                "degree must not exceed the denominator degree)",
                src("control.num"),
            )
    elif kind == "state_space":
        a, b, c = table["a"], table["b"], table["c"]
        n = len(a)
        if n > _L.MAX_CONTROLLER_ORDER or any(len(row) != n for row in a):
            raise _fail(
                "control.a",
                a,
                f"a square n x n matrix (rows of equal length n), n <= {_L.MAX_CONTROLLER_ORDER}",
                src("control.a"),
            )
        for name, vector in (("control.b", b), ("control.c", c)):
            if len(vector) != n:
                raise _fail(name, vector, f"{n} entries, one per row of control.a", src(name))


def unknown_control(value: Any, name: str = "control") -> UnknownControlError:
    """The error for a ``control`` that is none of the accepted forms."""
    valid = (*CONTROL_NAMES, "transfer_function", "state_space")
    text = _value_text(value)
    return UnknownControlError(
        f"unknown control {text}: valid controls are 'none' (passive), 'vc' (vibration "
        "cancellation), a [control] table with kind 'transfer_function' or 'state_space', "
        "a TransferFunctionController or StateSpaceController, or a scipy.signal LTI object",
        name,
        text,
        "one of " + ", ".join(repr(v) for v in valid),
        valid,
    )


# --------------------------------------------------------------------------------------
# Serialisation
# --------------------------------------------------------------------------------------


def to_json(config: Mapping[str, Any]) -> str:
    """The JSON the compiled core receives (absent optional values omitted)."""
    return json.dumps(config, allow_nan=False)


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, Sequence):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise TypeError(f"cannot write {value!r} as TOML")


def to_toml(config: Mapping[str, Any]) -> str:
    """Write a configuration as TOML, loadable again as a scenario file."""
    lines = []
    for key, value in config.items():
        if not isinstance(value, Mapping) and not _is_table_list(value):
            lines.append(f"{key} = {_toml_value(value)}")
    for key, value in config.items():
        if isinstance(value, Mapping):
            lines.extend(_toml_table(key, value))
    for key, value in config.items():
        if _is_table_list(value):
            # An array of tables (the trailing pantographs): [[key]], then its sub-tables.
            for item in value:
                lines.extend(_toml_table(key, item, header=f"[[{key}]]"))
    return "\n".join(lines) + "\n"


def _is_table_list(value: Any) -> bool:
    return (
        isinstance(value, Sequence)
        and not isinstance(value, str)
        and len(value) > 0
        and all(isinstance(v, Mapping) for v in value)
    )


def _toml_table(name: str, table: Mapping[str, Any], header: str = "") -> list[str]:
    lines = ["", header or f"[{name}]"]
    lines.extend(f"{k} = {_toml_value(v)}" for k, v in table.items() if not isinstance(v, Mapping))
    for k, v in table.items():
        if isinstance(v, Mapping):
            lines.extend(_toml_table(f"{name}.{k}", v))
    return lines


def describe_schema() -> str:
    """A Markdown table of every field: name, default, valid range and meaning."""
    rows = ["| field | default | valid | meaning |", "| --- | --- | --- | --- |"]

    def add(name: str, field: Field, kind: str = "") -> None:
        if field.default is _REQUIRED:
            default = "(required)"
        elif field.kind == "table":
            default = "(table)"
        else:
            default = "(absent)" if field.optional else _toml_value(field.default)
        label = f"{name} ({kind})" if kind else name
        rows.append(f"| `{label}` | `{default}` | {field.expected()} | {field.doc} |")
        for key, sub in (field.fields or {}).items():
            add(f"{name}.{key}", sub, kind)

    for key, field in schema().top.items():
        add(key, field)
    for section in schema().sections:
        if section in schema().plain:
            for key, field in schema().plain[section].items():
                add(f"{section}.{key}", field)
        else:
            tagged = schema().tagged[section]
            add(f"{section}.kind", tagged.kind_field())
            for kind, fields in tagged.kinds.items():
                for key, field in fields.items():
                    add(f"{section}.{key}", field, kind)
    return "\n".join(rows) + "\n"
