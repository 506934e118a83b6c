"""Hypothesis strategies for the property-based tests (tests/test_properties.py).

The configuration strategies are derived from the Field tables of pantors.config
(TOP, PLAIN_SECTIONS, TAGGED_SECTIONS): a field added to the schema is generated
automatically, valid (inside its documented range) or hostile (wrong type, huge
integer, NaN, out of range).
"""

from __future__ import annotations

import functools
from typing import Any

import numpy as np
from hypothesis import strategies as st

from pantors import config as schema
from pantors.config import Field

#: Values that are wrong for almost any field: other types, huge integers, non-finite.
HOSTILE: st.SearchStrategy[Any] = st.one_of(
    st.none(),
    st.booleans(),
    st.text(max_size=6),
    st.sampled_from([10**400, -(10**400), 2**64, 2**63, -1, 0, 1e308, -1e308, 5e-324]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(),
    st.complex_numbers(max_magnitude=10),
    st.lists(st.one_of(st.floats(), st.text(max_size=2), st.none()), max_size=3),
    st.dictionaries(st.text(max_size=3), st.integers(), max_size=2),
    st.just(np.float64("nan")),
    st.just(np.array([[1.0, 2.0], [3.0, 4.0]])),
)


def _float_in(field: Field, default: Any) -> st.SearchStrategy[float]:
    """A float inside the field's range: near the default, or anywhere, or at an edge."""
    low = -1e12 if field.low is None else field.low
    high = 1e12 if field.high is None else field.high
    anywhere = st.floats(
        min_value=low,
        max_value=high,
        exclude_min=field.low_open,
        exclude_max=field.high_open,
        allow_nan=False,
    )
    options = [anywhere]
    if isinstance(default, (int, float)) and not isinstance(default, bool) and default != 0:
        near = st.floats(min_value=-1.0, max_value=1.0).map(lambda e: float(default) * 10**e)
        options.append(near.filter(lambda x: schema._in_range(field, x)))
    return st.one_of(*options)


def valid_value(field: Field) -> st.SearchStrategy[Any]:
    """A value of the field's type inside its documented range."""
    default = None if field.optional or field.default is schema._REQUIRED else field.default
    if field.kind == "float":
        return _float_in(field, default)
    if field.kind == "int":
        low = int(field.low if field.low is not None else 0)
        high = int(field.high) if field.high is not None else schema.INT_MAX
        return st.integers(min_value=low, max_value=high)
    if field.kind == "bool":
        return st.booleans()
    if field.kind == "str":
        return st.sampled_from(field.choices)
    if field.kind == "floats":
        size = max(field.min_len, len(default) if isinstance(default, list) else 1)
        item = _float_in(field, None)
        return st.lists(item, min_size=field.min_len, max_size=size + 2)
    if field.kind == "matrix":
        return st.integers(0, 3).flatmap(
            lambda n: st.lists(
                st.lists(st.floats(-1e3, 1e3), min_size=n, max_size=n), min_size=n, max_size=n
            )
        )
    if field.kind == "table":
        return table(field.fields or {})
    raise AssertionError(field.kind)


def value(field: Field) -> st.SearchStrategy[Any]:
    """Mostly valid, sometimes hostile."""
    return st.one_of(valid_value(field), valid_value(field), valid_value(field), HOSTILE)


def table(fields: dict[str, Field]) -> st.SearchStrategy[dict[str, Any]]:
    """A table with a random subset of ``fields``."""
    if not fields:
        return st.just({})
    return st.fixed_dictionaries({}, optional={k: value(f) for k, f in fields.items()})


@functools.cache
def section(name: str) -> st.SearchStrategy[dict[str, Any]]:
    """A section's table: plain, or of a kind drawn from its kinds (built once per name)."""
    if name in schema.PLAIN_SECTIONS:
        return table(schema.PLAIN_SECTIONS[name])
    tagged = schema.TAGGED_SECTIONS[name]
    # One strategy per kind, built once: flatmap would otherwise rebuild the strategies of
    # every field of the kind at each draw (most of this module's cost).
    kinds = {
        kind: table(fields).map(lambda t, kind=kind: {"kind": kind, **t})
        for kind, fields in tagged.kinds.items()
    }
    return st.sampled_from(sorted(kinds)).flatmap(kinds.__getitem__)


def configuration() -> st.SearchStrategy[dict[str, Any]]:
    """A scenario mapping over the whole schema (any section, any field)."""
    top = st.fixed_dictionaries({}, optional={k: value(f) for k, f in schema.TOP.items()})
    sections = st.fixed_dictionaries({}, optional={s: section(s) for s in schema.SECTIONS})
    extra = st.one_of(
        st.just({}),
        st.just({}),
        st.dictionaries(st.sampled_from(["trailing", "typo", "wire"]), HOSTILE, max_size=1),
        st.lists(
            st.fixed_dictionaries({"distance": st.floats(0.0, 20.0)}), min_size=1, max_size=2
        ).map(lambda t: {"trailing": t, "x_start": 25.0}),
    )
    return st.tuples(top, sections, extra).map(lambda p: {**p[0], **p[1], **p[2]})


# -- small, short runs --------------------------------------------------------------------


@st.composite
def short_run(draw: st.DrawFn) -> dict[str, Any]:
    """Overrides of a short run on a small line (coarse elements, a few spans); every
    other field from the schema (mostly in range, sometimes hostile)."""
    kind = draw(st.sampled_from(["trolley", "trolley", "rigid", "catenary"]))
    cfg: dict[str, Any] = {"wire.kind": kind}
    pick = draw(st.sampled_from(["pantograph", "contact", "body_vibration", "control", "none"]))
    if pick != "none":
        for key, val in draw(section(pick)).items():
            cfg[f"{pick}.{key}"] = val
    dt = draw(st.sampled_from([5e-5, 1e-4, 2e-4, 5e-4, 1e-3]))
    cfg["solver.dt"] = dt
    cfg["output.interval"] = dt * draw(st.integers(1, 5))
    if kind == "rigid":
        cfg["wire.length"] = 20.0
        cfg["wire.amplitude"] = draw(st.floats(0.0, 0.05))
        span = 20.0
    else:
        span = draw(st.floats(5.0, 60.0))
        cfg["wire.span_length"] = span
        cfg["wire.n_spans"] = draw(st.integers(1, 2))
        cfg["wire.element_length"] = span / draw(st.integers(2, 12))
        if kind == "trolley":
            cfg["wire.holders_per_span"] = draw(st.integers(0, 6))
            cfg["wire.tension"] = draw(st.floats(2e3, 4e4))
        else:
            n = draw(st.integers(1, 5))
            cfg["wire.dropper_positions"] = [span * (i + 0.5) / n for i in range(n)]
            # The pre-sag of the 60 m default scaled with the span (a parabola).
            cfg["wire.presag"] = 0.055 * (span / 60.0) ** 2
    cfg["x_start"] = draw(st.floats(0.0, 0.5 * span))
    speed = draw(st.one_of(st.floats(0.0, 1000.0), st.sampled_from([0.0, 1000.0, 300.0])))
    steps = draw(st.integers(1, 200))
    cfg["duration"] = steps * dt
    if speed < 1e-3:
        speed = 0.0  # a stationary run (a subnormal speed would never leave the start)
    if speed > 0:
        # Stay on the line: at most the distance left, at this speed.
        room = (span - cfg["x_start"]) / (speed / 3.6)
        cfg["duration"] = max(min(cfg["duration"], 0.999 * room), dt)
    cfg["speed_kmh"] = speed
    if draw(st.integers(0, 3)) == 0:
        # The modal model (solver.modal), its cut mostly in range, sometimes hostile.
        cfg["solver.modal"] = True
        cfg["solver.modal_max_frequency"] = draw(
            st.one_of(
                st.floats(1.0, 2000.0),
                st.sampled_from([1e-3, 0.0, -5.0, 5000.0, float("nan"), float("inf")]),
            )
        )
    return cfg
