"""Study specifications: a base scenario, grid dimensions and random dimensions.

A specification is one TOML file, or the same structure as a Python mapping::

    name = "tension sweep"        # optional label
    seed = 2026                   # seeds the random dimensions (required when there are any)
    channels = ["contact_force"]  # optional: time series to keep (with "time")

    [base]
    scenario = "paper2013"        # preset name, or a TOML file (relative to the spec file)
    [base.overrides]              # dotted keys (quoted) or nested tables
    duration = 1.0
    "wire.element_length" = 0.5

    [metrics]                     # all optional
    f_nominal = 54.0              # N; default: each case's pantograph.static_force
    sample_interval = 0.02        # s, dt of the paper's eq. (2)
    section = [20.0, 80.0]        # m; default: the whole run
    lowpass_hz = 20.0             # Hz, filter of the statistics; 0: none

    [[grid]]                      # one axis over a list of values of one dotted key
    key = "speed_kmh"
    values = [250.0, 300.0]

    [[grid]]                      # an axis of named variants, each setting or scaling keys
    axis = "variant"
    cases = [
        { label = "nominal" },
        { label = "EA x2", scale = { "wire.contact_wire.axial_stiffness" = 2.0 } },
        { label = "light clamps", set = { "wire.clamp_mass_contact" = 0.1 } },
    ]

    [[random]]                    # a seeded random dimension
    key = "wire.tension"
    distribution = "normal"       # normal, uniform, lognormal, truncnormal, integers
    mean = 19600.0
    std = 200.0
    samples = 50
    axis = "sample"               # default "sample": dimensions on one axis are drawn jointly

A dotted key names any field of the resolved configuration: ``speed_kmh``,
``control.kind``, ``wire.contact_wire.tension``, an element of a list
(``pantograph.masses.0``) or of the further pantographs (``trailing.0.distance``).
Setting a ``kind`` starts its section afresh, as a layer of :mod:`pantors.config` does.

**Cases.** The cases are the Cartesian product of the axes: every grid axis, then every
random axis. Each case is fully determined by its resolved configuration (validated by
:func:`pantors.config.validate_config`); its identity (:func:`case_hash`) is the SHA-256
of the canonical JSON of that configuration and the pantors version.

**Seeding.** Sample ``i`` of the random dimension with key ``k`` is drawn by its own
generator, ``numpy.random.Generator(PCG64(SeedSequence(seed, spawn_key=(K, i))))`` with
``K`` the first 8 bytes of SHA-256(``k``) read as a little-endian integer. So a sample's
value depends on the study seed, the key and the sample index only: not on the order in
which cases run, on the number of samples, nor on the other dimensions.

Distributions and their parameters (``relative = true`` multiplies the base value by the
drawn number instead of replacing it):

=============== ============================== ==========================================
distribution    parameters                     draw
=============== ============================== ==========================================
normal          mean, std (>= 0)               ``rng.normal(mean, std)``
uniform         low, high (> low)              ``rng.uniform(low, high)``
lognormal       mu, sigma (>= 0) of ln(x)      ``rng.lognormal(mu, sigma)``
truncnormal     mean, std (> 0), low and/or    inverse CDF of the normal truncated to
                high                           [low, high] (``scipy.stats.truncnorm``) at
                                               ``rng.random()``
integers        low, high (> low)              ``rng.integers(low, high)`` (high
                                               excluded; e.g. seeds of irregularities)
=============== ============================== ==========================================
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import math
import numbers
import os
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .. import config as _config
from ..errors import ConfigError, UnknownKeyError
from .errors import StudySpecError, UnknownDistributionError, UnknownStudyKeyError

__all__ = [
    "DISTRIBUTIONS",
    "METRICS",
    "Axis",
    "Case",
    "GridDimension",
    "MetricSettings",
    "RandomDimension",
    "StudySpec",
    "builtin_specs",
    "canonical_json",
    "case_hash",
    "load_spec",
]

#: Parameters of each distribution: (required, optional).
DISTRIBUTIONS: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    "normal": (("mean", "std"), ()),
    "uniform": (("low", "high"), ()),
    "lognormal": (("mu", "sigma"), ()),
    "truncnormal": (("mean", "std"), ("low", "high")),
    "integers": (("low", "high"), ()),
}
_ALIASES = {"truncated_normal": "truncnormal", "gaussian": "normal", "log_normal": "lognormal"}

#: The metrics of every case: name -> (unit, meaning). One Dataset variable each.
METRICS: dict[str, tuple[str, str]] = {
    "cf": (
        "N m",
        "cost function CF of eq. (2) (Abdullah et al. 2013), sampled every sample_interval",
    ),
    "cf_full": (
        "N m",
        "CF at full resolution: |f - f_nominal| over distance on every output sample "
        "(pantors.metrics.cost_function_full)",
    ),
    "cf_phase_min": (
        "N m",
        "smallest eq. (2) CF over the phases of its sampling grid "
        "(pantors.metrics.cost_function_phase_spread)",
    ),
    "cf_phase_max": ("N m", "largest eq. (2) CF over the phases of its sampling grid"),
    "cf_full_end_zones": (
        "N m",
        "the part of cf_full in the run-in and run-out zones (pantors.sections.end_zones) "
        "within the section; NaN for a run without end zones",
    ),
    "mean": ("N", "mean contact force (low-pass filtered)"),
    "std": ("N", "standard deviation of the contact force (low-pass filtered)"),
    "max": ("N", "maximum contact force (low-pass filtered)"),
    "min": ("N", "minimum contact force (low-pass filtered)"),
    "mean_plus_3sigma": ("N", "statistical maximum, mean + 3 std"),
    "mean_minus_3sigma": ("N", "statistical minimum, mean - 3 std"),
    "contact_loss": ("1", "share of the evaluated time with zero contact force (0 to 1)"),
    "uplift": ("m", "largest vertical displacement of the wire at a support in the section"),
    "f_nominal": ("N", "nominal force of CF and cf_full"),
}

_TOP_KEYS = ("name", "description", "seed", "base", "grid", "random", "metrics", "channels")
_GRID_KEYS = ("key", "axis", "values", "cases")
_CASE_KEYS = ("label", "set", "scale")
_RANDOM_KEYS = ("key", "axis", "distribution", "samples", "relative")
_METRIC_KEYS = ("f_nominal", "sample_interval", "section", "lowpass_hz")
_TAGGED = tuple(_config.TAGGED_SECTIONS)
DEFAULT_RANDOM_AXIS = "sample"
#: Names a grid or random axis may not take (they are variables of the Dataset).
RESERVED = (*METRICS, "status", "case_hash", "config", "warnings", "error", "time")


def _err(name: str, value: Any, problem: str, expected: str = "", cls: type = StudySpecError):
    text = _config._value_text(value)
    return cls(f"study specification: {name} = {text}: {problem}", name, text, expected or problem)


def _check_keys(where: str, table: Mapping[str, Any], valid: Sequence[str]) -> None:
    """Raise UnknownStudyKeyError naming ``where.key`` for the first key not in ``valid``."""
    for key in table:
        if key not in valid:
            raise _err(
                f"{where}.{key}",
                table[key],
                f"unknown key; valid keys: {', '.join(valid)}",
                cls=UnknownStudyKeyError,
            )


def _is_real(value: Any) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


def _real(name: str, value: Any) -> float:
    if not _is_real(value) or not math.isfinite(float(value)):
        raise _err(name, value, "expected a finite number")
    return float(value)


def _flatten(prefix: str, value: Any, out: dict[str, Any]) -> dict[str, Any]:
    """Nested tables to dotted keys; anything that is not a mapping is a leaf."""
    if isinstance(value, Mapping):
        for key, sub in value.items():
            if not isinstance(key, str) or not key:
                raise _err(prefix or "key", key, "keys must be non-empty strings")
            _flatten(f"{prefix}.{key}" if prefix else key, sub, out)
    else:
        out[prefix] = value
    return out


def canonical_json(value: Any) -> str:
    """JSON with sorted keys and no spaces: the form that identities are hashed from."""
    return json.dumps(value, sort_keys=True, separators=(",", ":"), allow_nan=False)


def case_hash(config: Mapping[str, Any], version: str) -> str:
    """Identity of a case: SHA-256 (hex) of its resolved configuration and the version."""
    text = canonical_json({"config": config, "pantors": version})
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def package_version() -> str:
    import pantors

    return str(pantors.__version__)


# --------------------------------------------------------------------------------------
# Dotted keys on a configuration
# --------------------------------------------------------------------------------------


def _parts(key: str) -> list[str | int]:
    parts: list[str | int] = []
    for part in key.split("."):
        if not part:
            raise _err(key, key, "empty part in a dotted key", cls=UnknownStudyKeyError)
        parts.append(int(part) if part.isdigit() else part)
    return parts


def get_path(config: Mapping[str, Any], key: str) -> Any:
    """The value at a dotted key of a resolved configuration (KeyError when absent)."""
    node: Any = config
    for part in _parts(key):
        if isinstance(part, int):
            if not isinstance(node, list) or part >= len(node):
                raise KeyError(key)
            node = node[part]
        else:
            if not isinstance(node, Mapping) or part not in node:
                raise KeyError(key)
            node = node[part]
    return node


def set_path(config: dict[str, Any], key: str, value: Any, what: str) -> None:
    """Set a dotted key in a configuration layer (in place).

    A ``kind`` that changes clears its section first (its other keys belong to the old
    kind). Unknown names are left for the validation to report; an index past the end
    of a list is reported here.
    """
    parts = _parts(key)
    node: Any = config
    for depth, part in enumerate(parts[:-1]):
        here = ".".join(str(p) for p in parts[: depth + 1])
        if isinstance(part, int):
            if not isinstance(node, list) or part >= len(node):
                size = len(node) if isinstance(node, list) else 0
                raise _err(
                    key,
                    value,
                    f"unknown key in {what}: {here!r} does not exist (the list has {size} entries)",
                    cls=UnknownStudyKeyError,
                )
            node = node[part]
        else:
            if not isinstance(node, dict):
                raise _err(
                    key,
                    value,
                    f"unknown key in {what}: {here!r} is not a table",
                    cls=UnknownStudyKeyError,
                )
            if part not in node:
                node[part] = {}
            node = node[part]
    last = parts[-1]
    if isinstance(last, int):
        if not isinstance(node, list) or last >= len(node):
            size = len(node) if isinstance(node, list) else 0
            raise _err(
                key,
                value,
                f"unknown key in {what}: index {last} of a list of {size} entries",
                cls=UnknownStudyKeyError,
            )
        node[last] = value
        return
    if not isinstance(node, dict):
        raise _err(
            key,
            value,
            f"unknown key in {what}: the parent is not a table",
            cls=UnknownStudyKeyError,
        )
    if last == "kind" and node.get("kind") != value:
        node.clear()
    node[last] = value


def _scaled(key: str, base: Any, factor: float, what: str) -> Any:
    if _is_real(base):
        scaled = float(base) * factor
        return round(scaled) if isinstance(base, int) else scaled
    if isinstance(base, list) and all(_is_real(x) for x in base):
        return [float(x) * factor for x in base]
    raise _err(key, base, f"{what} scales a value that is not a number or a list of numbers")


# --------------------------------------------------------------------------------------
# Dimensions
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class GridDimension:
    """One grid axis. ``entries[i]`` are the (key, value) assignments of its i-th point,
    ``scales[i]`` the (key, factor) pairs; ``coords`` are its coordinate values."""

    axis: str
    key: str | None
    coords: tuple[Any, ...]
    entries: tuple[tuple[tuple[str, Any], ...], ...]
    scales: tuple[tuple[tuple[str, float], ...], ...]

    @property
    def size(self) -> int:
        return len(self.coords)

    def dotted_keys(self) -> list[str]:
        names = {k for entry in self.entries for k, _ in entry}
        names |= {k for entry in self.scales for k, _ in entry}
        return sorted(names)

    def to_dict(self) -> dict[str, Any]:
        if self.key is not None:
            return {"axis": self.axis, "key": self.key, "values": list(self.coords)}
        cases = []
        for label, entry, scale in zip(self.coords, self.entries, self.scales, strict=True):
            cases.append({"label": label, "set": dict(entry), "scale": dict(scale)})
        return {"axis": self.axis, "cases": cases}


@dataclass(frozen=True)
class RandomDimension:
    """A seeded random dimension: ``samples`` draws of ``distribution`` for ``key``."""

    key: str
    axis: str
    distribution: str
    params: Mapping[str, float]
    samples: int
    relative: bool = False

    def draw(self, seed: int, index: int) -> float | int:
        """Sample ``index``, from its own generator (see the module docstring)."""
        key_id = int.from_bytes(hashlib.sha256(self.key.encode("utf-8")).digest()[:8], "little")
        sequence = np.random.SeedSequence(seed, spawn_key=(key_id, index))
        rng = np.random.Generator(np.random.PCG64(sequence))
        p = self.params
        if self.distribution == "normal":
            return float(rng.normal(p["mean"], p["std"]))
        if self.distribution == "uniform":
            return float(rng.uniform(p["low"], p["high"]))
        if self.distribution == "lognormal":
            return float(rng.lognormal(p["mu"], p["sigma"]))
        if self.distribution == "integers":
            return int(rng.integers(int(p["low"]), int(p["high"])))
        if self.distribution == "truncnormal":
            from scipy.stats import truncnorm

            low = (p.get("low", -math.inf) - p["mean"]) / p["std"]
            high = (p.get("high", math.inf) - p["mean"]) / p["std"]
            return float(truncnorm.ppf(rng.random(), low, high, loc=p["mean"], scale=p["std"]))
        raise AssertionError(self.distribution)  # pragma: no cover - checked on parsing

    def to_dict(self) -> dict[str, Any]:
        return {
            "key": self.key,
            "axis": self.axis,
            "distribution": self.distribution,
            **dict(self.params),
            "samples": self.samples,
            "relative": self.relative,
        }


@dataclass(frozen=True)
class Axis:
    """One dimension of the result: its name, kind (grid or random) and coordinates."""

    name: str
    kind: str
    coords: tuple[Any, ...]

    @property
    def size(self) -> int:
        return len(self.coords)


@dataclass(frozen=True)
class MetricSettings:
    """How the metrics of a case are computed (see :mod:`pantors.metrics`)."""

    f_nominal: float | None = None
    sample_interval: float = 0.02
    section: tuple[float, float] | None = None
    lowpass_hz: float | None = 20.0

    def to_dict(self) -> dict[str, Any]:
        return {
            "f_nominal": self.f_nominal,
            "sample_interval": self.sample_interval,
            "section": None if self.section is None else list(self.section),
            "lowpass_hz": self.lowpass_hz,
        }


@dataclass(frozen=True)
class Case:
    """One case: its position in the result, its coordinates and resolved configuration."""

    index: tuple[int, ...]
    coords: Mapping[str, Any]
    config: Mapping[str, Any]
    hash: str

    def label(self) -> str:
        return " ".join(f"{k}={_short(v)}" for k, v in self.coords.items())


def _short(value: Any) -> str:
    return f"{value:.6g}" if isinstance(value, float) else str(value)


# --------------------------------------------------------------------------------------
# The specification
# --------------------------------------------------------------------------------------


@dataclass
class StudySpec:
    """A parsed, validated study specification (see the module docstring)."""

    base: dict[str, Any]
    grid: list[GridDimension] = field(default_factory=list)
    random: list[RandomDimension] = field(default_factory=list)
    seed: int | None = None
    metrics: MetricSettings = field(default_factory=MetricSettings)
    channels: tuple[str, ...] = ()
    name: str = ""
    description: str = ""
    base_label: str = ""
    version: str = field(default_factory=package_version)
    _cases: list[Case] | None = field(default=None, repr=False)

    # -- axes ---------------------------------------------------------------------------

    @property
    def axes(self) -> list[Axis]:
        """The dimensions of the result, grid axes first, then random axes."""
        axes = [Axis(d.axis, "grid", d.coords) for d in self.grid]
        for name in self.random_axes():
            n = next(d.samples for d in self.random if d.axis == name)
            axes.append(Axis(name, "random", tuple(range(n))))
        return axes

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(a.size for a in self.axes)

    @property
    def size(self) -> int:
        """Number of cells of the result (cases, counting repeated configurations)."""
        return math.prod(self.shape)

    def random_axes(self) -> list[str]:
        names: list[str] = []
        for d in self.random:
            if d.axis not in names:
                names.append(d.axis)
        return names

    def samples(self) -> dict[str, list[float | int]]:
        """The drawn values of every random dimension, by key, in sample order."""
        if not self.random:
            return {}
        seed = int(self.seed if self.seed is not None else 0)
        return {d.key: [d.draw(seed, i) for i in range(d.samples)] for d in self.random}

    # -- identity -----------------------------------------------------------------------

    def to_dict(self) -> dict[str, Any]:
        """The normalised specification, with the base as its resolved configuration."""
        return {
            "name": self.name,
            "description": self.description,
            "seed": self.seed,
            "base": {"scenario": self.base_label, "resolved": self.base},
            "grid": [d.to_dict() for d in self.grid],
            "random": [d.to_dict() for d in self.random],
            "metrics": self.metrics.to_dict(),
            "channels": list(self.channels),
        }

    def fingerprint(self) -> str:
        """SHA-256 of everything that shapes the results: the normalised specification
        (without its name and description), the pantors version and the names of the
        metrics (a store of another metric set is another study's)."""
        doc = self.to_dict()
        doc.pop("name")
        doc.pop("description")
        doc["base"].pop("scenario")
        identity = {"spec": doc, "pantors": self.version, "metrics": list(METRICS)}
        return hashlib.sha256(canonical_json(identity).encode("utf-8")).hexdigest()

    # -- cases --------------------------------------------------------------------------

    def cases(self) -> list[Case]:
        """Every case, resolved and validated, in C order of the axes.

        Raises:
            StudySpecError: (or a subclass) naming the dimension, the key and the problem.
        """
        if self._cases is None:
            self._check_keys()
            drawn = self.samples()
            random_axes = self.random_axes()
            ranges = [range(a.size) for a in self.axes]
            cases = []
            for index in itertools.product(*ranges):
                cases.append(self._case(index, drawn, random_axes))
            self._cases = cases
        return self._cases

    def _assignments(
        self,
        index: Sequence[int],
        drawn: Mapping[str, Sequence[float | int]],
        random_axes: Sequence[str],
    ) -> tuple[list[tuple[str, Any, str]], dict[str, Any]]:
        """The (key, value, origin) assignments of one case and its coordinates."""
        assignments: list[tuple[str, Any, str]] = []
        coords: dict[str, Any] = {}
        for dim, i in zip(self.grid, index, strict=False):
            coords[dim.axis] = dim.coords[i]
            what = f"grid dimension {dim.axis!r}"
            for key, value in dim.entries[i]:
                assignments.append((key, value, what))
            for key, factor in dim.scales[i]:
                assignments.append((key, _scale_marker(factor), what))
        sample_of = dict(zip(random_axes, index[len(self.grid) :], strict=True))
        for dim in self.random:
            i = sample_of[dim.axis]
            coords[dim.axis] = i
            value = drawn[dim.key][i]
            what = f"random dimension {dim.key!r} (sample {i})"
            assignments.append((dim.key, _scale_marker(value) if dim.relative else value, what))
        return assignments, coords

    def _resolve(self, assignments: Sequence[tuple[str, Any, str]]) -> dict[str, Any]:
        layer = copy.deepcopy(self.base)
        # kinds first: a new kind clears its section, then its keys are set
        ordered = sorted(assignments, key=lambda a: 0 if a[0].endswith(".kind") else 1)
        for key, value, what in ordered:
            if isinstance(value, _ScaleMarker):
                try:
                    base = get_path(self.base, key)
                except KeyError:
                    raise _err(
                        key,
                        value.factor,
                        f"unknown key in {what}: it has no value in the base configuration "
                        "to scale",
                        cls=UnknownStudyKeyError,
                    ) from None
                value = _scaled(key, base, value.factor, what)
            set_path(layer, key, value, what)
        try:
            return _config.validate_config(layer)
        except UnknownKeyError as exc:
            whats = "; ".join(sorted({w for _, _, w in assignments}))
            raise UnknownStudyKeyError(
                f"study specification: unknown key {exc.name!r} ({whats}): {exc}",
                exc.name,
                exc.value,
                exc.expected,
            ) from None
        except ConfigError as exc:
            whats = "; ".join(sorted({w for _, _, w in assignments}))
            raise StudySpecError(
                f"study specification: a case of {whats} is invalid: {exc}",
                exc.name,
                exc.value,
                exc.expected,
            ) from None

    def _check_keys(self) -> None:
        """Resolve each dimension alone at its first point, so that a bad key is reported
        against its own dimension."""
        seed = int(self.seed if self.seed is not None else 0)
        for dim in self.grid:
            what = f"grid dimension {dim.axis!r}"
            for i in range(dim.size):
                entry = [(k, v, what) for k, v in dim.entries[i]]
                entry += [(k, _scale_marker(f), what) for k, f in dim.scales[i]]
                self._resolve(entry)
        for dim in self.random:
            value = dim.draw(seed, 0)
            what = f"random dimension {dim.key!r} (sample 0)"
            self._resolve([(dim.key, _scale_marker(value) if dim.relative else value, what)])

    def _case(
        self,
        index: tuple[int, ...],
        drawn: Mapping[str, Sequence[float | int]],
        random_axes: Sequence[str],
    ) -> Case:
        assignments, coords = self._assignments(index, drawn, random_axes)
        config = self._resolve(assignments)
        return Case(index, coords, config, case_hash(config, self.version))

    def iter_unique(self) -> Iterator[tuple[str, list[Case]]]:
        """Cases grouped by identity (equal configurations are computed once)."""
        groups: dict[str, list[Case]] = {}
        for case in self.cases():
            groups.setdefault(case.hash, []).append(case)
        yield from groups.items()


@dataclass(frozen=True)
class _ScaleMarker:
    factor: float


def _scale_marker(factor: float) -> _ScaleMarker:
    return _ScaleMarker(float(factor))


# --------------------------------------------------------------------------------------
# Parsing
# --------------------------------------------------------------------------------------


def load_spec(
    spec: StudySpec | Mapping[str, Any] | str | os.PathLike[str],
) -> StudySpec:
    """Parse and validate a study specification: a TOML file, a mapping or a StudySpec.

    A name of :func:`builtin_specs` (``"paper"``, ``"en50318"``) loads the specification
    shipped with pantors that runs the same cases as ``pantors paper`` or ``pantors
    validate en50318``.

    Every case is resolved here, so that a bad specification fails before any case runs.

    Raises:
        StudySpecError: (a :class:`~pantors.errors.ConfigError`) naming the key and the
            problem: an unknown dotted key, an empty value list, an unknown distribution,
            a negative standard deviation, ...
        ScenarioFileError: the specification file (or the base scenario) cannot be read.
    """
    if isinstance(spec, StudySpec):
        spec.cases()
        return spec
    root: Path | None = None
    if isinstance(spec, str) and spec in builtin_specs() and not Path(spec).exists():
        spec = _builtin_path(spec)
    if isinstance(spec, (str, os.PathLike)):
        path = Path(spec)
        raw = _config.read_toml(path)
        root = path.resolve().parent
    elif isinstance(spec, Mapping):
        raw = dict(spec)
    else:
        raise StudySpecError(
            f"a study specification must be a TOML file, a mapping or a StudySpec, got "
            f"{type(spec).__name__}",
            "spec",
            _config._value_text(spec),
            "a path, a mapping or a StudySpec",
        )
    parsed = _parse(raw, root)
    parsed.cases()
    return parsed


def builtin_specs() -> list[str]:
    """Names of the study specifications shipped with pantors (``paper``, ``en50318``)."""
    from importlib import resources

    folder = resources.files("pantors.study").joinpath("specs")
    return sorted(e.name[: -len(".toml")] for e in folder.iterdir() if e.name.endswith(".toml"))


def _builtin_path(name: str) -> Path:
    from importlib import resources

    return Path(str(resources.files("pantors.study").joinpath("specs", f"{name}.toml")))


def _parse(raw: Mapping[str, Any], root: Path | None) -> StudySpec:
    for key in raw:
        if key not in _TOP_KEYS:
            raise _err(
                str(key),
                raw[key],
                f"unknown key of a study specification; valid keys: {', '.join(_TOP_KEYS)}",
                cls=UnknownStudyKeyError,
            )
    base, base_label = _parse_base(raw.get("base", {}), root)
    grid = _parse_grid(raw.get("grid", []))
    random = _parse_random(raw.get("random", []))
    seed = raw.get("seed")
    if seed is not None and (
        not isinstance(seed, numbers.Integral) or isinstance(seed, bool) or int(seed) < 0
    ):
        raise _err("seed", seed, "expected an integer >= 0")
    if random and seed is None:
        raise _err(
            "seed",
            None,
            "required when the study has random dimensions (it makes the samples reproducible)",
            "an integer >= 0",
        )
    channels = raw.get("channels", [])
    if not isinstance(channels, (list, tuple)) or not all(
        isinstance(c, str) and c for c in channels
    ):
        raise _err("channels", channels, "expected a list of channel names")
    channels = tuple(dict.fromkeys(c for c in channels if c != "time"))
    name = raw.get("name", "")
    description = raw.get("description", "")
    for key, value in (("name", name), ("description", description)):
        if not isinstance(value, str):
            raise _err(key, value, "expected a string")
    spec = StudySpec(
        base=base,
        grid=grid,
        random=random,
        seed=None if seed is None else int(seed),
        metrics=_parse_metrics(raw.get("metrics", {})),
        channels=channels,
        name=name,
        description=description,
        base_label=base_label,
    )
    _check_axes(spec)
    return spec


def _parse_base(raw: Any, root: Path | None) -> tuple[dict[str, Any], str]:
    if not isinstance(raw, Mapping):
        raise _err("base", raw, "expected a table {scenario, overrides}")
    _check_keys("base", raw, ("scenario", "overrides"))
    scenario = raw.get("scenario", "paper2013")
    label = scenario if isinstance(scenario, str) else "(mapping)"
    if isinstance(scenario, str) and scenario not in _config.list_scenarios() and root:
        candidate = Path(scenario)
        if not candidate.is_absolute():
            scenario = str(root / candidate)
    if not isinstance(scenario, (str, Mapping)):
        raise _err("base.scenario", scenario, "expected a preset name, a file or a table")
    base = _config.resolve_config(scenario)
    overrides = raw.get("overrides", {})
    if not isinstance(overrides, Mapping):
        raise _err("base.overrides", overrides, "expected a table of dotted keys")
    layer = copy.deepcopy(base)
    flat = _flatten("", overrides, {})
    for key in sorted(flat, key=lambda k: 0 if k.endswith(".kind") else 1):
        set_path(layer, key, flat[key], "base.overrides")
    try:
        return _config.validate_config(layer), label
    except UnknownKeyError as exc:
        raise UnknownStudyKeyError(
            f"study specification: unknown key {exc.name!r} in base.overrides: {exc}",
            exc.name,
            exc.value,
            exc.expected,
        ) from None
    except ConfigError as exc:
        raise StudySpecError(
            f"study specification: base.overrides: {exc}", exc.name, exc.value, exc.expected
        ) from None


def _coordinate(name: str, values: Sequence[Any]) -> tuple[Any, ...]:
    """Grid values must be scalars of one type (they become the axis coordinate)."""
    if all(isinstance(v, (bool, np.bool_)) for v in values):
        out: tuple[Any, ...] = tuple(bool(v) for v in values)
    elif all(isinstance(v, numbers.Integral) and not isinstance(v, bool) for v in values):
        out = tuple(int(v) for v in values)
    elif all(_is_real(v) for v in values):
        out = tuple(_real(name, v) for v in values)
    elif all(isinstance(v, str) for v in values):
        out = tuple(values)
    else:
        raise _err(
            name,
            list(values),
            "grid values must be numbers, booleans or strings, all of one type; to set lists "
            "or several keys per point, use a cases axis (cases = [{label, set, scale}])",
        )
    if len(set(out)) != len(out):
        raise _err(name, list(values), "repeated values on one axis")
    return out


def _parse_grid(raw: Any) -> list[GridDimension]:
    if isinstance(raw, Mapping):  # shorthand: {dotted key: values}
        raw = [{"key": k, "values": v} for k, v in _flatten("", raw, {}).items()]
    if not isinstance(raw, (list, tuple)):
        raise _err("grid", raw, "expected a list of tables [[grid]]")
    dims = []
    for n, item in enumerate(raw):
        where = f"grid[{n}]"
        if not isinstance(item, Mapping):
            raise _err(where, item, "expected a table {key, values} or {axis, cases}")
        _check_keys(where, item, _GRID_KEYS)
        if "cases" in item:
            dims.append(_parse_cases_axis(where, item))
            continue
        key = item.get("key")
        if not isinstance(key, str) or not key:
            raise _err(f"{where}.key", key, "expected a dotted key such as 'speed_kmh'")
        values = item.get("values")
        if not isinstance(values, (list, tuple)):
            raise _err(key, values, f"{where}: expected a list of values")
        if not values:
            raise _err(key, values, f"empty value list in {where}: give at least one value")
        axis = item.get("axis", key)
        _check_axis_name(f"{where}.axis", axis)
        coords = _coordinate(key, values)
        dims.append(
            GridDimension(
                axis=axis,
                key=key,
                coords=coords,
                entries=tuple(((key, v),) for v in coords),
                scales=tuple(() for _ in coords),
            )
        )
    return dims


def _parse_cases_axis(where: str, item: Mapping[str, Any]) -> GridDimension:
    axis = item.get("axis")
    _check_axis_name(f"{where}.axis", axis)
    cases = item["cases"]
    if not isinstance(cases, (list, tuple)):
        raise _err(f"{where}.cases", cases, "expected a list of tables {label, set, scale}")
    if not cases:
        raise _err(f"{where}.cases", cases, "empty value list: give at least one case")
    labels, entries, scales = [], [], []
    for m, case in enumerate(cases):
        name = f"{where}.cases[{m}]"
        if not isinstance(case, Mapping):
            raise _err(name, case, "expected a table {label, set, scale}")
        _check_keys(name, case, _CASE_KEYS)
        label = case.get("label")
        if not isinstance(label, str) or not label:
            raise _err(f"{name}.label", label, "expected a non-empty label")
        sets = _flatten("", case.get("set", {}), {})
        factors = _flatten("", case.get("scale", {}), {})
        for key, factor in factors.items():
            _real(f"{name}.scale.{key}", factor)
        labels.append(label)
        entries.append(tuple(sorted(sets.items())))
        scales.append(tuple(sorted((k, float(f)) for k, f in factors.items())))
    if len(set(labels)) != len(labels):
        raise _err(f"{where}.cases", labels, "repeated labels on one axis")
    return GridDimension(axis, None, tuple(labels), tuple(entries), tuple(scales))


def _check_axis_name(name: str, axis: Any) -> None:
    if not isinstance(axis, str) or not axis:
        raise _err(name, axis, "expected a non-empty axis name")
    if axis in RESERVED:
        raise _err(name, axis, f"axis names may not be one of {', '.join(RESERVED)}")


def _parse_random(raw: Any) -> list[RandomDimension]:
    if not isinstance(raw, (list, tuple)):
        raise _err("random", raw, "expected a list of tables [[random]]")
    dims = []
    for n, item in enumerate(raw):
        where = f"random[{n}]"
        if not isinstance(item, Mapping):
            raise _err(where, item, "expected a table {key, distribution, ..., samples}")
        key = item.get("key")
        if not isinstance(key, str) or not key:
            raise _err(f"{where}.key", key, "expected a dotted key such as 'wire.tension'")
        name = item.get("distribution")
        name = _ALIASES.get(name, name) if isinstance(name, str) else name
        if name not in DISTRIBUTIONS:
            raise _err(
                f"{key}.distribution",
                item.get("distribution"),
                f"unknown distribution in {where}; valid: {', '.join(DISTRIBUTIONS)}",
                f"one of {', '.join(DISTRIBUTIONS)}",
                cls=UnknownDistributionError,
            )
        required, optional = DISTRIBUTIONS[name]
        for k in item:
            if k not in _RANDOM_KEYS and k not in required and k not in optional:
                raise _err(
                    f"{where}.{k}",
                    item[k],
                    f"unknown key for a {name} dimension; valid keys: "
                    f"{', '.join((*_RANDOM_KEYS, *required, *optional))}",
                    cls=UnknownStudyKeyError,
                )
        params: dict[str, float] = {}
        for k in required:
            if k not in item:
                raise _err(f"{key}.{k}", None, f"the {name} distribution of {where} needs {k}")
            params[k] = _real(f"{key}.{k}", item[k])
        for k in optional:
            if k in item:
                params[k] = _real(f"{key}.{k}", item[k])
        _check_params(key, name, params, where)
        samples = item.get("samples")
        if not isinstance(samples, numbers.Integral) or isinstance(samples, bool) or samples < 1:
            raise _err(f"{key}.samples", samples, f"{where}: expected an integer >= 1")
        relative = item.get("relative", False)
        if not isinstance(relative, bool):
            raise _err(f"{key}.relative", relative, "expected true or false")
        axis = item.get("axis", DEFAULT_RANDOM_AXIS)
        _check_axis_name(f"{where}.axis", axis)
        dims.append(RandomDimension(key, axis, name, params, int(samples), relative))
    return dims


def _check_params(key: str, name: str, p: Mapping[str, float], where: str) -> None:
    for sigma in ("std", "sigma"):
        if sigma in p and p[sigma] < 0:
            raise _err(
                f"{key}.{sigma}",
                p[sigma],
                f"negative σ in {where}: a standard deviation must be >= 0",
                ">= 0",
            )
    if name in ("uniform", "integers") and not p["high"] > p["low"]:
        raise _err(f"{key}.high", p["high"], f"{where}: high must be above low = {p['low']:g}")
    if name == "integers" and not (float(p["low"]).is_integer() and float(p["high"]).is_integer()):
        raise _err(f"{key}.low", p["low"], f"{where}: integers needs integer low and high")
    if name == "truncnormal":
        if p["std"] <= 0:
            raise _err(f"{key}.std", p["std"], f"{where}: a truncated normal needs std > 0")
        if "low" not in p and "high" not in p:
            raise _err(f"{key}.low", None, f"{where}: a truncated normal needs low or high")
        if "low" in p and "high" in p and not p["high"] > p["low"]:
            raise _err(f"{key}.high", p["high"], f"{where}: high must be above low")


def _parse_metrics(raw: Any) -> MetricSettings:
    if not isinstance(raw, Mapping):
        raise _err("metrics", raw, "expected a table")
    _check_keys("metrics", raw, _METRIC_KEYS)
    f_nominal = raw.get("f_nominal")
    if f_nominal is not None:
        f_nominal = _real("metrics.f_nominal", f_nominal)
    interval = _real("metrics.sample_interval", raw.get("sample_interval", 0.02))
    if interval <= 0:
        raise _err("metrics.sample_interval", interval, "expected a number > 0 (s)")
    section = raw.get("section")
    if section is not None:
        if not isinstance(section, (list, tuple)) or len(section) != 2:
            raise _err("metrics.section", section, "expected [x_from, x_to] in m")
        lo, hi = (_real("metrics.section", x) for x in section)
        if not hi > lo:
            raise _err("metrics.section", section, "expected x_from < x_to")
        section = (lo, hi)
    lowpass = raw.get("lowpass_hz", 20.0)
    if lowpass is not None and lowpass is not False:
        lowpass = _real("metrics.lowpass_hz", lowpass)
        if lowpass < 0:
            raise _err("metrics.lowpass_hz", lowpass, "expected a number >= 0 (0: no filter)")
    lowpass = lowpass if lowpass else None
    return MetricSettings(f_nominal, interval, section, lowpass)


def _check_axes(spec: StudySpec) -> None:
    seen: dict[str, str] = {}
    for dim in spec.grid:
        if dim.axis in seen:
            raise _err(f"{dim.axis}", dim.axis, "two grid dimensions have this axis name")
        seen[dim.axis] = "grid"
    keys: dict[str, str] = {}
    for dim in spec.grid:
        for key in dim.dotted_keys():
            if key in keys and keys[key] != dim.axis:
                raise _err(key, key, f"set by two dimensions ({keys[key]!r} and {dim.axis!r})")
            keys[key] = dim.axis
    sizes: dict[str, int] = {}
    for dim in spec.random:
        if seen.get(dim.axis) == "grid":
            raise _err(dim.key, dim.axis, f"random axis {dim.axis!r} is also a grid axis")
        if dim.key in keys:
            raise _err(
                dim.key, dim.key, f"set by two dimensions ({keys[dim.key]!r} and the random one)"
            )
        keys[dim.key] = dim.axis
        if dim.axis in sizes and sizes[dim.axis] != dim.samples:
            raise _err(
                f"{dim.key}.samples",
                dim.samples,
                f"random dimensions on axis {dim.axis!r} must have the same sample count "
                f"({sizes[dim.axis]}); give this one another axis for a product of samples",
            )
        sizes[dim.axis] = dim.samples
        if dim.key in seen or dim.key in RESERVED:
            raise _err(dim.key, dim.key, "a random key may not equal an axis or metric name")
