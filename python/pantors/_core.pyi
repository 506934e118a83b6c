"""Type stubs of the compiled extension ``pantors._core`` (crates/pantors-py).

The extension is a thin layer over the Rust core: it takes JSON text, runs with the GIL
released, and returns numpy arrays and JSON text. Use the Python API (``pantors.run_case``,
``pantors.transfer_functions``) rather than these functions directly: it validates the
configuration first and wraps the results.

Errors are raised as the classes of ``pantors.errors``: ``ConfigError(message, name,
value, expected)``, ``ConvergenceError(message, time, step, residual)`` and
``InternalError(message)`` (the core's typed internal error, or a Rust panic caught at the
boundary).
"""

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "__version__",
    "_core_error_for_tests",
    "_panic_for_tests",
    "body_vibration_rms_json",
    "run_case_json",
    "transfer_functions",
    "validate_config_json",
]

__version__: str

def run_case_json(config_json: str) -> tuple[dict[str, NDArray[np.float64]], str]:
    """Run one case from its fully resolved configuration (JSON text).

    Returns the recorded channels (float64 arrays: ``time``, ``contact_position``,
    ``contact_force``, ``in_contact``, ``wire_height_at_contact``,
    ``pantograph_displacement`` (n_out x n_masses), ``strip_displacement``,
    ``frame_displacement``, ``body_displacement``, ``body_velocity``, ``control_force``,
    ``support_displacement`` (n_out x n_supports), ``holder_displacement``
    (n_out x n_holders), ``holder_force`` (n_out x n_holders: tension of each holder or
    dropper, N), ``step_time`` and ``step_newton_iterations`` (one per step)) and
    the metadata as JSON text with the keys ``resolved``, ``stats``, ``warnings``,
    ``wall_time``, ``wave_speed``, ``support_positions``, ``holder_positions``,
    ``n_dofs``, ``body_vibration_rms`` (the RMS values of a ``psd`` body vibration, as
    :func:`body_vibration_rms_json`; null for the other kinds), ``version``, and
    ``solver_warnings`` (``{"kind", "message"}`` per warning of the solver about its own
    work). ``stats`` holds the solver counters, among them ``factorizations`` (static and
    time loop), ``static_factorizations``, ``back_substitutions`` and ``linearized``
    (``solver.linearized``: one factorization in the time loop, one back-substitution per
    step; docs/linearized.md).

    Raises:
        pantors.errors.ConfigError: the configuration is invalid.
        pantors.errors.ConvergenceError: a step did not converge.
        pantors.errors.InternalError: a panic in the core.
    """

def transfer_functions(pantograph_json: str) -> str:
    """The pantograph's G1, G2, K and K unreduced as JSON text.

    The argument is a ``[pantograph]`` table as JSON. The result is
    ``{"g1": {"num": [...], "den": [...]}, "g2": ..., "k": ..., "k_unreduced": ...}``
    with coefficients in descending powers of s.

    Raises:
        pantors.errors.ConfigError: the pantograph parameters are invalid.
    """

def schema_json() -> str:
    """The configuration schema as JSON: every field's kind, default, range, unit and doc
    (top level, each section and each kind of a tagged section), the limits of the rules
    between fields, the controller inputs and the preset names."""

def preset_json(name: str) -> str:
    """A preset as the core parses it from its embedded TOML, as JSON.

    Raises:
        ConfigError: ``name`` is not a preset.
    """

def validate_config_json(config_json: str) -> str:
    """Validate a configuration and return it resolved (defaults filled in), as JSON.

    Raises:
        pantors.errors.ConfigError: the configuration is invalid.
    """

def body_vibration_rms_json(body_vibration_json: str) -> str:
    """The RMS values of a ``[body_vibration]`` table of kind ``psd``, as JSON text.

    ``{"displacement": m, "velocity": m/s, "acceleration": m/s^2, "psd_rms": ..., "f_min":
    Hz, "f_max": Hz, "lines": n}``, or ``null`` for the other kinds.

    Raises:
        pantors.errors.ConfigError: the table is invalid.
    """

def _panic_for_tests() -> None:
    """Panic on purpose inside the binding's guard (for the tests of InternalError).

    Raises:
        pantors.errors.InternalError: always.
    """

def _core_error_for_tests(kind: str) -> None:
    """Raise a core error of ``kind`` through the binding's error mapping (for tests):
    ``"internal"`` and ``"wire_internal"`` (the typed internal error of either crate) and
    ``"invalid_model"``.

    Raises:
        pantors.errors.InternalError: for ``"internal"`` and ``"wire_internal"``.
        pantors.errors.ConfigError: for ``"invalid_model"`` or an unknown kind.
    """
