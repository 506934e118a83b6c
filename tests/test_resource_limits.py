"""Resource bounds, Ctrl-C and the well-posed edges of the valid range (issue 15).

Resource-hungry cases run in a child process under an address-space limit
(``resource.setrlimit(RLIMIT_AS)``, the ``ulimit -v 4000000`` of the issue), so that an
allocation the core failed to refuse would kill the child, not the test session.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import pantors
from pantors.errors import ConfigError

pytestmark = pytest.mark.core

#: The issue's limit: ``ulimit -v 4000000`` (kB).
ADDRESS_LIMIT = 4_000_000 * 1024

_PYTHON = Path(pantors.__file__).resolve().parent.parent


def _child(code: str, timeout: float = 300.0, limit: int | None = ADDRESS_LIMIT) -> dict:
    """Run ``code`` in a fresh interpreter (under the address-space limit); it prints one
    JSON line, returned here. The child must exit normally."""
    prologue = "import resource\n"
    if limit is not None:
        prologue += f"resource.setrlimit(resource.RLIMIT_AS, ({limit}, {limit}))\n"
    env = dict(os.environ, PYTHONPATH=str(_PYTHON))
    proc = subprocess.run(
        [sys.executable, "-c", prologue + textwrap.dedent(code)],
        capture_output=True,
        text=True,
        timeout=timeout,
        env=env,
    )
    assert proc.returncode == 0, f"child died ({proc.returncode}): {proc.stderr[-2000:]}"
    return json.loads(proc.stdout.strip().splitlines()[-1])


_REFUSE = """
import json, pantors
cases = {cases}
out = {{}}
for label, kwargs in cases.items():
    try:
        pantors.run_case(kwargs.pop("speed", 300.0), "none", **kwargs)
        out[label] = ["ran", "", ""]
    except pantors.PantorsError as exc:
        out[label] = [type(exc).__name__, getattr(exc, "name", ""), str(exc)]
print(json.dumps(out))
"""

#: The oversized reproducers of issue 15, each with the field its refusal names.
OVERSIZED: dict[str, tuple[dict, str]] = {
    "1 um elements": (
        {"overrides": {"wire.n_spans": 1, "wire.element_length": 1e-6, "duration": 0.01}},
        "wire.element_length",
    ),
    "1e7 m spans": (
        {"overrides": {"wire.span_length": 1e7, "duration": 0.01}},
        "wire.element_length",
    ),
    "1000-span catenary at 1 cm": (
        {
            "scenario": "en50318",
            "overrides": {"wire.n_spans": 1000, "wire.element_length": 0.01, "duration": 0.01},
        },
        "wire.element_length",
    ),
    "1000 holders x 1000 spans": (
        {
            "overrides": {
                "wire.n_spans": 1000,
                "wire.holders_per_span": 1000,
                "duration": 0.01,
            }
        },
        "wire.element_length",
    ),
    "every step of an hour": (
        {
            "speed": 0.0,
            "overrides": {"duration": 3600.0, "output.interval": 2e-4, "solver.dt": 2e-4},
        },
        "output.interval",
    ),
    "2000 trailing pantographs": (
        {
            "overrides": {
                "x_start": 99.0,
                "trailing": [{"distance": 0.04 * (k + 1)} for k in range(2000)],
            }
        },
        "trailing",
    ),
}


def test_oversized_cases_are_refused_under_a_4gb_limit() -> None:
    """Each reproducer is refused with a ConfigError naming its field and giving the
    estimate, in a child under ``ulimit -v 4000000`` that must not abort.
    Reference: the issue's list of reproducers."""
    cases = {label: kwargs for label, (kwargs, _) in OVERSIZED.items()}
    out = _child(_REFUSE.format(cases=repr(cases)))
    for label, (_, field) in OVERSIZED.items():
        cls, name, message = out[label]
        assert cls == "ConfigError", (label, cls, message)
        assert name == field, (label, name, message)
        if field != "trailing":
            assert "estimated" in message and "solver.max_memory" in message, message


def test_max_memory_is_a_setting() -> None:
    """``solver.max_memory`` defaults to 2e9 bytes and is range-checked in Python and the
    core alike. Reference: the documented default and range [1e7, 1e12]."""
    cfg = pantors.build_config(300.0)
    assert cfg["solver"]["max_memory"] == 2e9
    with pytest.raises(ConfigError) as info:
        pantors.build_config(300.0, overrides={"solver.max_memory": 1e3})
    assert info.value.name == "solver.max_memory"
    # A small limit refuses the paper case itself, naming the estimate.
    with pytest.raises(ConfigError, match="estimated"):
        pantors.run_case(
            300.0,
            "none",
            overrides={
                "solver.max_memory": 1e7,
                "x_end": 1.0,
                "output.interval": 2e-4,
                "wire.element_length": 0.01,
            },
        )


_CTRL_C = """
import json, sys, time
import pantors
print("ready", flush=True)
try:
    pantors.run_case(0.0, "none", overrides={"duration": 200.0, "output.interval": 1e-2})
    print(json.dumps({"outcome": "finished"}), flush=True)
except KeyboardInterrupt as exc:
    caught = time.monotonic()
    part = exc.partial_result
    print(json.dumps({
        "outcome": "KeyboardInterrupt",
        "caught": caught,
        "samples": 0 if part is None else len(part.time),
        "finite": part is not None and bool(all(
            __import__("numpy").isfinite(part[k]).all() for k in part.channels)),
        "interrupted": None if part is None else part.metadata.get("interrupted"),
    }), flush=True)
except BaseException as exc:
    print(json.dumps({"outcome": type(exc).__name__, "message": str(exc)}), flush=True)
"""


def _interrupt_after(script: str, delay: float) -> tuple[dict[str, Any], float, str]:
    """Runs ``script`` in a child process, sends it SIGINT ``delay`` s after it printed
    ``ready``, and returns its last JSON report, the CLOCK_MONOTONIC time of the signal and
    the tail of its stderr."""
    env = dict(os.environ, PYTHONPATH=str(_PYTHON))
    proc = subprocess.Popen(
        [sys.executable, "-c", script],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    try:
        assert proc.stdout is not None
        assert proc.stdout.readline().strip() == "ready"
        time.sleep(delay)
        sent = time.monotonic()
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    return json.loads(out.strip().splitlines()[-1]), sent, err[-2000:]


def test_ctrl_c_stops_a_long_run_within_half_a_second() -> None:
    """SIGINT to a process in its first run_case (a run of minutes) raises KeyboardInterrupt
    within 0.5 s of the signal, with the steps done on ``exc.partial_result``.
    Reference: the issue's bound (0.5 s; the core polls every 5 ms). The latency is the
    difference of CLOCK_MONOTONIC readings in the two processes."""
    report, sent, err = _interrupt_after(_CTRL_C, 3.0)  # into the time loop
    assert report["outcome"] == "KeyboardInterrupt", (report, err)
    latency = report["caught"] - sent
    assert 0.0 <= latency < 0.5, latency
    assert report["samples"] > 10
    assert report["finite"] and report["interrupted"] is True


_THREAD = """
import json, threading, time, signal, os
import numpy as np
import pantors
box = {}
def work():
    r = pantors.run_case(300.0, "none", overrides={"x_end": 30.0})
    box["samples"] = len(r.time)
    box["finite"] = bool(np.isfinite(r.contact_force).all())
    box["interrupted"] = r.metadata.get("interrupted")
t = threading.Thread(target=work)
t.start()
time.sleep(1.0)
outcome = "no interrupt"
try:
    os.kill(os.getpid(), signal.SIGINT)
    while t.is_alive():
        t.join(0.05)
except KeyboardInterrupt:
    outcome = "KeyboardInterrupt in the main thread"
t.join()
print(json.dumps({"outcome": outcome, **box}))
"""


def test_ctrl_c_with_a_run_in_another_thread() -> None:
    """Python delivers signals to the main thread only: Ctrl-C raises KeyboardInterrupt there,
    and a run in another thread is not interrupted (it completes with its full result).
    Reference: the documented behaviour (Python's signal module)."""
    report = _child(_THREAD, limit=None)
    assert report["outcome"] == "KeyboardInterrupt in the main thread"
    assert report["finite"] and report["interrupted"] is False
    # 30 m at 300 km/h is 0.36 s: 1 ms samples at 0, 0.001, ..., 0.36 s.
    assert report["samples"] == 361


def test_run_ends_at_the_line_end() -> None:
    """The contact point stops at the line end exactly (the last step is shortened).
    Reference: the line lengths (100 m paper line, 50 m one span). Tolerance 1e-9 m."""
    r = pantors.run_case(350.0, "none")
    assert r.contact_position.max() <= 100.0 + 1e-9
    assert abs(r.contact_position[-1] - 100.0) < 1e-9
    assert abs(r.time[-1] - 100.0 / (350.0 / 3.6)) < 1e-12
    one = pantors.run_case(350.0, "none", overrides={"wire.n_spans": 1})
    assert one.contact_position.max() <= 50.0 + 1e-9
    assert np.isfinite(one.contact_force).all()


def test_transfer_functions_with_overflowing_coefficients_raise() -> None:
    """Stiffnesses of 1e300 overflow the coefficients (products of up to 3n parameters):
    a ConfigError naming the field. Reference: IEEE 754 range (1.8e308)."""
    with pytest.raises(ConfigError) as info:
        pantors.transfer_functions({"stiffnesses": [1e300] * 3})
    assert info.value.name.startswith("pantograph.stiffnesses")
    # Dampings have no upper bound; 1e300 passes the range and overflows the coefficients.
    with pytest.raises(ConfigError) as info:
        pantors.transfer_functions({"dampings": [1e300] * 3})
    assert info.value.name.startswith("pantograph.dampings")
    tf = pantors.transfer_functions()
    assert all(np.isfinite(v).all() for part in tf.values() for v in part.values())


def test_pantographs_closer_than_the_minimum_spacing_are_refused() -> None:
    """Pantographs 5 cm apart are refused (minimum 1 m); 1 m apart they run.
    Reference: the documented minimum spacing."""
    with pytest.raises(ConfigError) as info:
        pantors.build_config(
            300.0,
            overrides={"x_start": 50.0, "trailing": [{"distance": 0.05 * k} for k in (1, 2, 3)]},
        )
    assert info.value.name == "trailing[0].distance"
    with pytest.raises(ConfigError) as info:
        pantors.build_config(
            300.0,
            overrides={"x_start": 50.0, "trailing": [{"distance": 0.05 * k} for k in range(1, 51)]},
        )
    assert info.value.name == "trailing"
    r = pantors.run_case(
        300.0,
        "none",
        overrides={"x_start": 50.0, "x_end": 52.0, "trailing": [{"distance": 1.0}]},
    )
    assert np.isfinite(r["contact_force_2"]).all()


_CTRL_C_MODAL = """
import json, time
import pantors
print("ready", flush=True)
try:
    pantors.run_case(300.0, "none", scenario="en50318",
                     overrides={"solver.modal": True, "solver.modal_max_frequency": 300.0})
    print(json.dumps({"outcome": "finished"}), flush=True)
except KeyboardInterrupt:
    print(json.dumps({"outcome": "KeyboardInterrupt", "caught": time.monotonic()}), flush=True)
except BaseException as exc:
    print(json.dumps({"outcome": type(exc).__name__, "message": str(exc)}), flush=True)
"""


def test_ctrl_c_stops_the_modal_eigen_solution_within_half_a_second() -> None:
    """SIGINT during the modal model's eigen solution (EN 50318 with the modes up to 300 Hz:
    thousands of Lanczos steps, minutes of work) raises KeyboardInterrupt within 0.5 s.
    Reference: the same bound as the time loop's (the Lanczos loop polls once per step, a
    few ms)."""
    # Past the static solve, into the Lanczos steps.
    report, sent, err = _interrupt_after(_CTRL_C_MODAL, 4.0)
    assert report["outcome"] == "KeyboardInterrupt", (report, err)
    latency = report["caught"] - sent
    assert 0.0 <= latency < 0.5, latency
