"""The linearized mode (``solver.linearized``): the config key, the CLI and a short run.

The run tests need the compiled extension (marked ``core``). The paper case's comparison
with the nonlinear mode over whole runs is in ``crates/panto/tests/test_linearized.rs`` and
``docs/linearized.md``; here a short stretch (x_end = 10 m) checks that the Python layer
passes the key, that the channels are complete and that the counters show one
factorization in the time loop.
"""

from __future__ import annotations

import numpy as np
import pytest

import pantors
from pantors import config
from pantors.cli import main
from pantors.errors import ConfigError

SHORT = {"x_end": 10.0}


def test_config_accepts_linearized() -> None:
    cfg = config.resolve_config(speed_kmh=300, overrides={"solver.linearized": True})
    assert cfg["solver"]["linearized"] is True
    assert config.resolve_config(speed_kmh=300)["solver"]["linearized"] is False


def test_config_rejects_a_non_bool_linearized() -> None:
    with pytest.raises(ConfigError, match=r"solver\.linearized"):
        config.resolve_config(speed_kmh=300, overrides={"solver.linearized": 3.5})


@pytest.mark.core
def test_linearized_run_matches_nonlinear() -> None:
    nl = pantors.run_case(300, overrides=SHORT)
    li = pantors.run_case(300, overrides={**SHORT, "solver.linearized": True})
    assert li.stats["linearized"] is True and nl.stats["linearized"] is False
    assert li.stats["factorizations"] - li.stats["static_factorizations"] == 1
    assert li.stats["residual_evaluations"] == 0
    assert li.stats["steps"] == nl.stats["steps"]
    assert li.contact_force.shape == nl.contact_force.shape
    assert li.pantograph_displacement.shape == nl.pantograph_displacement.shape
    std_nl, std_li = np.std(nl.contact_force), np.std(li.contact_force)
    assert abs(std_li / std_nl - 1.0) < 0.02
    assert abs(np.mean(li.contact_force) / np.mean(nl.contact_force) - 1.0) < 0.01


@pytest.mark.core
def test_cli_set_linearized(capsys: pytest.CaptureFixture[str]) -> None:
    import json

    args = ["run", "--speed", "300", "--set", "x_end=5", "--set", "solver.linearized=true"]
    assert main([*args, "--json"]) == 0
    payload = json.loads(capsys.readouterr().out)
    assert payload["metrics"]["cf"] > 0
