"""Property-based tests (issue 15, part 6): nothing a user types ends in anything but a
result with finite channels or a PantorsError.

Generated inputs go through the configuration schema (strategies derived from its Field
tables, tests/_strategies.py), the controllers, the file readers (scenario TOML,
CaseResult.load) and the command line. The rule is the issue's: a result whose channels
are all finite, or a PantorsError (a ConfigError naming a real field: never the core's
catch-all name ``config``); never another exception, never a crash. Runs that could need
much memory go to a child process under an address-space limit, so that a crash there is
a failed test, not a dead test run.

Profiles (tests/conftest.py): ``ci``, derandomized, the default; ``thorough``, ten times
as many random cases: ``HYPOTHESIS_PROFILE=thorough python -m pytest
tests/test_properties.py``.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import subprocess
import sys
import tempfile
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import assume, event, given, note, settings
from hypothesis import strategies as st

import _strategies as gen
import pantors
from conftest import hypothesis_examples, make_result
from pantors import CaseResult, ConfigError, PantorsError
from pantors.cli import main
from pantors.config import to_json, to_toml, tomllib


def _check_error(exc: PantorsError) -> None:
    """A ConfigError must name a field (never empty, never the core's catch-all)."""
    if isinstance(exc, ConfigError):
        assert exc.name not in ("", "config"), f"a ConfigError without a field: {exc}"
        assert str(exc)


def _check_result(result: CaseResult) -> None:
    assert len(result.time) >= 1
    for name, channel in result.channels.items():
        assert np.isfinite(channel).all(), f"channel {name} is not finite"


# -- the configuration schema --------------------------------------------------------------


@pytest.mark.core
@settings(max_examples=hypothesis_examples(900))
@given(gen.configuration())
def test_schema_accepts_what_the_core_accepts(scenario: dict[str, Any]) -> None:
    """Python resolves a configuration or raises a named ConfigError; what Python
    accepts, the core's validation accepts too (one set of limits)."""
    try:
        resolved = pantors.resolve_config(scenario)
    except PantorsError as exc:
        _check_error(exc)
        return
    core = pantors._native.core("validate_config_json")
    try:
        core.validate_config_json(to_json(resolved))
    except PantorsError as exc:
        # The memory estimate (crates/panto/src/resources.rs) exists in the core only, on
        # purpose: it depends on the whole line and run (a catenary at 1 km/h records for
        # hours), and Python meets it when the case is validated or run.
        if not (isinstance(exc, ConfigError) and "solver.max_memory" in str(exc)):
            pytest.fail(f"Python accepted, the core refused: {exc} ({type(exc).__name__})")
        return
    # The resolved configuration survives a TOML round trip (what `config --toml` prints).
    assert pantors.resolve_config(_toml_scenario(resolved)) == resolved


def _toml_scenario(resolved: dict[str, Any]) -> dict[str, Any]:
    return tomllib.loads(to_toml(resolved))


@settings(max_examples=hypothesis_examples(200))
@given(
    st.dictionaries(
        st.one_of(st.text(max_size=20), st.sampled_from(["solver.dt", "wire.contact_wire.x"])),
        gen.HOSTILE,
        max_size=3,
    ),
    st.one_of(st.none(), gen.HOSTILE),
)
def test_overrides_and_speed_of_any_form(overrides: dict[str, Any], speed: Any) -> None:
    try:
        pantors.build_config(speed, overrides=overrides)
    except PantorsError as exc:
        _check_error(exc)


# -- controllers ------------------------------------------------------------------------------

_ARRAYISH = st.one_of(
    gen.HOSTILE,
    st.lists(st.floats(-1e3, 1e3), min_size=0, max_size=4),
    st.lists(st.lists(st.floats(-1e3, 1e3), max_size=3), max_size=3),
    st.builds(np.asarray, st.lists(st.floats(-1e3, 1e3), min_size=1, max_size=4)),
)


@settings(max_examples=hypothesis_examples(300))
@given(
    st.sampled_from(["tf", "ss"]),
    st.lists(_ARRAYISH, min_size=4, max_size=4),
    st.one_of(st.just("body_displacement"), gen.HOSTILE),
    st.one_of(st.none(), st.floats(0.1, 1e3), gen.HOSTILE),
)
def test_controller_constructors(kind: str, arrays: list[Any], inp: Any, limit: Any) -> None:
    try:
        if kind == "tf":
            ctrl: Any = pantors.TransferFunctionController(
                arrays[0], arrays[1], input=inp, saturation=limit
            )
        else:
            ctrl = pantors.StateSpaceController(
                arrays[0], arrays[1], arrays[2], arrays[3], input=inp, actuator_bandwidth_hz=limit
            )
        pantors.build_config(300, ctrl)
    except PantorsError as exc:
        _check_error(exc)


# -- short runs in this process --------------------------------------------------------------


def _run(overrides: dict[str, Any], control: Any = None) -> None:
    speed = overrides.pop("speed_kmh")
    note(repr((speed, control, overrides)))
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            result = pantors.run_case(speed, control, overrides=overrides)
    except pantors.ConvergenceError:
        # Allowed by the rule (a PantorsError). Counted in the statistics
        # (--hypothesis-show-statistics): inputs inside the documented ranges that the
        # solver does not hold yet (issue 15 part 4 narrows the ranges or the solver).
        event("ConvergenceError")
        return
    except PantorsError as exc:
        _check_error(exc)
        event(f"{type(exc).__name__}: {getattr(exc, 'name', '')}")
        return
    event("result")
    _check_result(result)


@pytest.mark.core
@settings(max_examples=hypothesis_examples(400))
@given(gen.short_run())
def test_short_runs_give_finite_channels_or_a_pantors_error(overrides: dict[str, Any]) -> None:
    _run(overrides)


@pytest.mark.core
@settings(max_examples=hypothesis_examples(150))
@given(
    gen.short_run(),
    st.lists(st.floats(-1e4, 1e4), min_size=1, max_size=3),
    st.lists(st.floats(-1e4, 1e4), min_size=1, max_size=4),
)
def test_short_runs_with_a_controller(
    overrides: dict[str, Any], num: list[float], den: list[float]
) -> None:
    try:
        ctrl = pantors.TransferFunctionController(num, den, saturation=500.0)
    except PantorsError as exc:
        _check_error(exc)
        return
    for key in [k for k in overrides if k.startswith("control.")]:
        del overrides[key]
    _run(overrides, ctrl)


# -- runs that may need much memory: in a child process under an address-space limit -------

_CHILD = r"""
import json, resource, sys, warnings
limit = int(sys.argv[1])
resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
import numpy as np
import pantors
speed, overrides = json.loads(sys.stdin.read())
warnings.simplefilter("ignore")
try:
    r = pantors.run_case(speed, "none", overrides=overrides)
except pantors.PantorsError as exc:
    print(json.dumps(["error", type(exc).__name__, getattr(exc, "name", ""), str(exc)]))
else:
    finite = all(bool(np.isfinite(c).all()) for c in r.channels.values())
    print(json.dumps(["result", finite]))
"""

#: The address-space limit of the child, bytes (as the issue's `ulimit -v 4000000`).
CHILD_LIMIT = 4_000_000 * 1024


def _unknowns(overrides: dict[str, Any]) -> float:
    """The number of unknowns, roughly: 4 per ANCF node (two wires for a catenary) and 4 per
    holder (a trolley line of 342 spans with 164 holders each has 225 727, by the core's
    ``stats["n_dofs"]``)."""
    length = overrides["wire.span_length"] * overrides["wire.n_spans"]
    nodes = length / overrides["wire.element_length"]
    holders = overrides.get("wire.holders_per_span", 0) * overrides["wire.n_spans"]
    return 4 * nodes * (2 if overrides["wire.kind"] == "catenary" else 1) + 4 * holders


@st.composite
def _sized_run(draw: st.DrawFn) -> dict[str, Any]:
    """A trolley wire or catenary of any size in the schema's range, run for two steps."""
    kind = draw(st.sampled_from(["trolley", "catenary"]))
    span = 10 ** draw(st.floats(0.0, 7.0))
    return {
        "wire.kind": kind,
        "wire.span_length": span,
        "wire.n_spans": int(10 ** draw(st.floats(0.0, 3.0))),
        "wire.element_length": span / 10 ** draw(st.floats(0.0, 4.0)),
        **(
            {"wire.holders_per_span": draw(st.integers(0, 1000))}
            if kind == "trolley"
            else {"wire.dropper_positions": [span / 2]}
        ),
        "solver.dt": 1e-4,
        "duration": 2e-4,
    }


@pytest.mark.core
@settings(max_examples=hypothesis_examples(10))
@given(overrides=_sized_run(), speed=st.floats(0.0, 1000.0))
def test_large_lines_in_a_child_process_never_crash(
    overrides: dict[str, Any], speed: float, package_env_for_hypothesis: dict[str, str]
) -> None:
    # Lines beyond solver.max_memory are refused by the core's estimate before any
    # allocation (tests/test_resource_limits.py); the ones drawn here stay under 1e5
    # unknowns so that each child runs in about a second (a 2.3e5-unknown line needs 13 s
    # for its static solution alone).
    assume(_unknowns(overrides) <= 1e5)
    proc = subprocess.run(
        [sys.executable, "-c", _CHILD, str(CHILD_LIMIT)],
        input=json.dumps([speed, overrides]),
        capture_output=True,
        text=True,
        env=package_env_for_hypothesis,
        timeout=300,
        check=False,
    )
    note(proc.stderr[-2000:])
    assert proc.returncode == 0, f"the child crashed (status {proc.returncode})"
    outcome = json.loads(proc.stdout.strip().splitlines()[-1])
    event(f"{outcome[0]}: {outcome[1]} {outcome[2] if len(outcome) > 2 else ''}")
    if outcome[0] == "result":
        assert outcome[1], "a result with non-finite channels"
    elif outcome[1] == "ConfigError":
        assert outcome[2] not in ("", "config"), outcome


@pytest.fixture(scope="module")
def package_env_for_hypothesis() -> dict[str, str]:
    env = dict(os.environ)
    root = str(Path(pantors.__file__).resolve().parent.parent)
    env["PYTHONPATH"] = os.pathsep.join([root, *filter(None, [env.get("PYTHONPATH")])])
    return env


# -- file readers ---------------------------------------------------------------------------

_PRESET = (Path(pantors.__file__).parent / "presets" / "paper2013.toml").read_bytes()


@st.composite
def _mutated(draw: st.DrawFn, data: bytes) -> bytes:
    """``data`` with a few bytes changed, cut, or spliced with random bytes."""
    how = draw(st.sampled_from(["flip", "cut", "splice", "random"]))
    if how == "random":
        return draw(st.binary(max_size=400))
    if how == "cut":
        return data[: draw(st.integers(0, len(data)))]
    out = bytearray(data)
    if how == "splice":
        at = draw(st.integers(0, len(out)))
        out[at:at] = draw(st.binary(min_size=1, max_size=40))
        return bytes(out)
    for _ in range(draw(st.integers(1, 8))):
        at = draw(st.integers(0, len(out) - 1))
        out[at] = draw(st.integers(0, 255))
    return bytes(out)


@settings(max_examples=hypothesis_examples(300))
@given(
    st.one_of(
        _mutated(_PRESET),
        st.text(max_size=300).map(lambda t: t.encode("utf-8")),
        st.builds(
            lambda c, n: b"x = " + c[0] * n + c[1] * n + b"\n",
            st.sampled_from([(b"[", b"]"), (b"{a=", b"}")]),
            st.integers(0, 3000),
        ),
    )
)
def test_scenario_files_of_any_content(data: bytes) -> None:
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "scenario.toml"
        path.write_bytes(data)
        try:
            pantors.build_config(scenario=path)
        except PantorsError as exc:
            _check_error(exc)


@pytest.mark.core
@settings(max_examples=hypothesis_examples(200))
@given(st.one_of(st.sampled_from(["paper2013", "en50318"]), st.text(max_size=100)))
def test_core_presets_of_any_name(name: str) -> None:
    # The core's preset input (pantors._core.preset_json): a preset's resolved JSON, or a
    # ConfigError naming `scenario`; never a crash.
    from pantors import _native

    core = _native.core("preset_json")
    if name not in pantors.config.schema().presets:
        with pytest.raises(ConfigError) as exc:
            core.preset_json(name)
        _check_error(exc.value)
        assert exc.value.name == "scenario"
        return
    config = json.loads(core.preset_json(name))
    assert pantors.config.validate_config(config)["speed_kmh"] == config["speed_kmh"]


_SMALL = make_result(n=20, n_steps=40, n_holders=3)


def _saved(suffix: str) -> dict[str, bytes]:
    with tempfile.TemporaryDirectory() as folder:
        files = _SMALL.write(Path(folder) / f"r{suffix}")
        return {p.name: p.read_bytes() for p in files}


_SAVED_NPZ = _saved(".npz")
_SAVED_CSV = _saved(".csv")


@settings(max_examples=hypothesis_examples(250))
@given(
    st.sampled_from(["npz", "csv"]).flatmap(
        lambda kind: st.tuples(
            st.just(kind),
            st.sampled_from(sorted(_SAVED_NPZ if kind == "npz" else _SAVED_CSV)),
        )
    ),
    st.data(),
)
def test_result_files_of_any_damage(which: tuple[str, str], data: st.DataObject) -> None:
    kind, damaged = which
    files = dict(_SAVED_NPZ if kind == "npz" else _SAVED_CSV)
    files[damaged] = data.draw(_mutated(files[damaged]))
    with tempfile.TemporaryDirectory() as folder:
        for name, content in files.items():
            (Path(folder) / name).write_bytes(content)
        try:
            result = CaseResult.load(Path(folder) / f"r.{kind}")
        except pantors.ResultFileError:
            return  # any other exception fails the test
    for channel in result.channels.values():
        assert channel.dtype == np.float64


def test_result_file_naming_an_unsupported_zip_version_is_a_result_file_error() -> None:
    # Found by the property test above: a damaged "version needed to extract" field of the
    # central directory (here 6.4) makes zipfile raise NotImplementedError, which must
    # reach the user as a ResultFileError like any other damage.
    content = bytearray(_SAVED_NPZ["r.npz"])
    at = content.find(b"PK\x01\x02")
    assert at >= 0
    content[at + 6 : at + 8] = (64).to_bytes(2, "little")
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "r.npz"
        path.write_bytes(bytes(content))
        with pytest.raises(pantors.ResultFileError, match=r"damaged|cannot|not"):
            CaseResult.load(path)


# -- the command line ---------------------------------------------------------------------

_SPEEDS = st.sampled_from(["300", "300", "200", "0", "-5", "1e400", "nan", "abc", "1000", "120.5"])
_CONTROLS = st.sampled_from(["none", "vc", "bogus", "transfer_function"])
_SETS = st.sampled_from(
    [
        "x_end=1.5",
        "duration=0.01",
        "solver.dt=0.01",
        "solver.dt=1e-4",
        "wire.element_length=1.0",
        "contact.stiffness=1e400",
        "body_vibration.seed=18446744073709551616",
        "body_vibration.kind=none",
        "control.kind=vc",
        "pantograph.masses=[1, 2]",
        "wire.diameter=1e-9",
        "x=",
        "=",
        "nonsense",
        "speed_kmh=200",
    ]
)
_SCENARIOS = st.sampled_from(["paper2013", "nonexistent.toml", "/dev/zero", "noscenario"])
_NOISE = st.lists(
    st.sampled_from(["--json", "--toml", "--schema", "--list", "-h", "--bogus", "1", "--section"]),
    max_size=2,
)


def _option(flag: str, values: st.SearchStrategy[str]) -> st.SearchStrategy[list[str]]:
    return st.one_of(st.just([]), values.map(lambda v: [flag, v]))


def _sets() -> st.SearchStrategy[list[str]]:
    return st.lists(_SETS, max_size=3).map(lambda xs: [w for x in xs for w in ("--set", x)])


@st.composite
def _argv(draw: st.DrawFn) -> list[str]:
    """An argument vector: a command with options drawn from valid and invalid values."""
    command = draw(
        st.sampled_from(["config", "run", "tf", "identify", "validate", "paper", "study"])
    )
    argv = [command]
    if command in ("config", "run"):
        speed = draw(_option("--speed", _SPEEDS)) if command == "config" else ["--speed"]
        if command == "run":
            speed.append(draw(_SPEEDS))
        argv += speed + draw(_option("--control", _CONTROLS))
        argv += draw(_option("--scenario", _SCENARIOS)) + draw(_sets())
    if command == "config":
        argv += draw(st.sampled_from([[], ["--toml"], ["--schema"], ["--list"]]))
    if command == "run":
        argv += draw(st.sampled_from([[], ["--json"]]))
        argv += draw(_option("--save", st.sampled_from(["r.npz", "r.csv", "r.xyz", "sub/r.npz"])))
        argv += draw(_option("--plot", st.sampled_from(["f.png", "f.xyz", "r.json"])))
        argv += draw(_option("--lowpass", st.sampled_from(["0", "20", "-1", "nan"])))
        argv += draw(st.sampled_from([[], ["--section", "0", "0.5"], ["--section", "5", "1"]]))
        argv += ["--set", "x_end=1.0"]  # short runs: this last x_end wins
    if command == "tf":
        argv += draw(_sets())
    if command == "paper":
        # --workers 0: the cases in this process (a process pool per example would spend
        # the test's time on starting processes; the pool has tests of its own).
        argv += ["--out", draw(st.sampled_from(["study", "r.npz"])), "--no-progress"]
        argv += ["--workers", "0"]
        argv += ["--speeds", draw(st.sampled_from(["300", "-1", "abc"]))]
        argv += ["--controls", draw(_CONTROLS)]
        argv += [*draw(_sets()), "--set", "x_end=1.0"]
    if command == "validate":
        # Only the refusals: a full EN 50318 run takes a minute.
        argv += [draw(st.sampled_from(["en50318", "bogus"])), "--speeds", "100"]
        argv += draw(st.sampled_from([[], ["--scheduler", "tcp://127.0.0.1:1"]]))
    if command == "study":
        # The tables of a finished store (STORE: the test's small study) and the refusals
        # of a missing path or a file that is no store.
        argv += ["status", draw(st.sampled_from(["STORE", "missing.zarr", "data.csv"]))]
        argv += draw(st.sampled_from([[], ["--summary"]]))
        against = st.sampled_from(["speed_kmh=300", "speed_kmh=1e9", "sample=0", "input", "=1"])
        argv += draw(_option("--against", against))
        argv += draw(_option("--metrics", st.sampled_from(["std", "nope"])))
    if command == "identify":
        argv += [draw(st.sampled_from(["missing.csv", "data.csv"]))]
        argv += draw(st.sampled_from([[], ["--model", "9mass"], ["--kind", "bogus"]]))
    if draw(st.integers(0, 9)) == 0:
        argv += draw(_NOISE)
    return argv


@pytest.fixture(scope="module")
def small_store(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A finished study store of two short cases (speeds 200 and 300 km/h)."""
    import pantors.study

    out = tmp_path_factory.mktemp("store") / "s.zarr"
    spec = {
        "base": {
            "scenario": "paper2013",
            "overrides": {"duration": 0.2, "wire.element_length": 1.0},
        },
        "grid": [{"key": "speed_kmh", "values": [200.0, 300.0]}],
    }
    pantors.study.run(spec, out, workers=0, progress=False)
    return out


@pytest.mark.core
@settings(max_examples=hypothesis_examples(150))
@given(_argv())
def test_command_line_argument_vectors(small_store: Path, argv: list[str]) -> None:
    argv = [str(small_store) if a == "STORE" else a for a in argv]
    command = argv[0]
    note(repr(argv))
    here = os.getcwd()
    out, err = io.StringIO(), io.StringIO()
    with tempfile.TemporaryDirectory() as folder:
        os.chdir(folder)
        (Path(folder) / "data.csv").write_text("frequency_hz,re,im\n1,0.1,0.2\n", "utf-8")
        try:
            with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
                status = main(argv)
        except SystemExit as exc:  # argparse: a usage error (2) or --help (0)
            status = 0 if exc.code == 0 else (-1 if exc.code != 2 else 2)
        finally:
            os.chdir(here)
    event(f"{command}: exit status {status}")
    assert status in (0, 1, 2, 3), (status, err.getvalue())
    assert "Traceback" not in err.getvalue()
