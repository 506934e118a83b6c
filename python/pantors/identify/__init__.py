"""Identification of the lumped pantograph from an excitation (shaker) experiment.

The model is the chain of :mod:`pantors` (``crates/panto/src/pantograph.rs``): ``n``
masses from the contact strip (index 0) to the frame (index ``n-1``); spring ``k[i]`` and
damper ``c[i]`` join masses ``i`` and ``i+1``, and the last pair joins the frame to the
car-body roof. In the frequency domain ``Z(iω) Y = F`` with the dynamic stiffness
``Z = K - ω² M + iω C`` (tridiagonal, symmetric; the roof is held still unless it is the
excitation).

:func:`fit_pantograph` fits the masses, stiffnesses and dampings (any of them can be
held at known values) to

* a measured frequency response: frequencies in Hz and the complex FRF from a stated
  excitation to a stated response, or
* time series of the excitation and the response, from which it estimates the FRF with
  the H1 estimator (``Pxy / Pxx``, Welch averaging) and weights each frequency by its
  coherence; ``method="time"`` then refines the fit on the time series themselves.

Excitations (``input``): ``"force_strip"`` (a force on the contact strip, roof still),
``"force_frame"`` (a force on the frame, where the control force acts) and ``"base"``
(the roof moves; the FRF is the transmissibility response / roof motion). Responses
(``output``): ``"strip"``, ``"head"`` (mass 1, chains of 3 or more masses), ``"frame"``
or a mass index. ``kind``: ``"receptance"`` (displacement per newton) or
``"accelerance"`` (acceleration per newton). For a base excitation both kinds are the
same dimensionless ratio (displacement over displacement equals acceleration over
acceleration).

Conventions: ``H(f) = Y(s)/F(s)`` at ``s = i 2π f`` (the ``scipy.signal`` convention,
time dependence ``exp(+iωt)``), so a driving-point receptance has ``Im H <= 0``.

**Scale.** With a force excitation the FRF is in physical units (m/N or m/s²/N) and
fixes every parameter. A base excitation measures a ratio only: multiplying every mass,
stiffness and damping by the same factor leaves it unchanged, so at least one parameter
must be held at a known value (``fixed={"m1": 12.0}``); otherwise :class:`ModelError`.

The fit is :func:`scipy.optimize.least_squares` on the logarithms of the parameters
(positivity), with an analytic Jacobian. The residuals are the complex FRF errors
relative to a smoothed magnitude (±3 % in frequency; the measured one, then, in a final
pass, the fitted one), so every frequency counts and not only the resonance peaks, and
weighted by the coherence when there is one. Several starts (a random screening around
the scaled initial model, each improved by a short local fit) guard against local
minima. The result gives each parameter's standard uncertainty from the Jacobian
(``s² (JᵀJ)⁻¹`` in log space, i.e. relative, inflated for residuals correlated along
the frequency axis), flags the poorly determined ones (relative std above a threshold,
at the search bound, along a null direction of J, or differing between two equally
good minima), and gives the natural frequencies and damping ratios of the fitted chain;
:attr:`IdentificationResult.pantograph` is a ``[pantograph]`` section for
:func:`pantors.run_case`.

:func:`excitation_experiment` simulates such a test of a given model in the time
domain (exact first-order-hold discretisation, oversampled), with sensor noise.

The code is split by job, one module each: ``model`` (the chain, its exact FRF and
modes), ``frf`` (measured data, the H1 estimate, coherence weights, CSV files),
``experiment`` (the simulated shaker test), ``fit`` (the least-squares fit),
``result`` (the fitted model and its plot) and ``errors``. Every public name is
importable from ``pantors.identify`` itself.
"""

from __future__ import annotations

# isort: off
# In the order of the single identify.py before the split: the API reference
# (docs/api.md, members_order: source) lists the names in the order of these imports.
# The "X as X" names were module-level there and stay importable from here; as before,
# they are not in __all__.
from .model import (
    FloatArray as FloatArray,
    ComplexArray as ComplexArray,
    max_masses as max_masses,
    INPUTS,
    OUTPUTS,
    KINDS,
)
from .fit import (
    MIN_FREQUENCIES as MIN_FREQUENCIES,
    WEIGHTINGS as WEIGHTINGS,
    METHODS as METHODS,
)
from .experiment import EXCITATIONS
from .errors import IdentificationError, DataError, ModelError, FitError
from .model import chain_frf, chain_modes
from .frf import FrequencyResponse, h1_estimate
from .experiment import Experiment, excitation_experiment
from .result import IdentificationResult
from .fit import fit_pantograph
from .result import plot_fit
from .frf import read_csv
from .model import parse_model

# isort: on

__all__ = [
    "EXCITATIONS",
    "INPUTS",
    "KINDS",
    "OUTPUTS",
    "DataError",
    "Experiment",
    "FitError",
    "FrequencyResponse",
    "IdentificationError",
    "IdentificationResult",
    "ModelError",
    "chain_frf",
    "chain_modes",
    "excitation_experiment",
    "fit_pantograph",
    "h1_estimate",
    "parse_model",
    "plot_fit",
    "read_csv",
]
