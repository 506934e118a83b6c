"""Sweeps and Monte Carlo studies: local by default, on a Dask cluster when asked.

::

    import pantors.study
    run = pantors.study.run("examples/en50318_sensitivity.toml", out="sens.zarr")
    ds = pantors.study.open("sens.zarr")      # an xarray.Dataset, one variable per metric

* :mod:`pantors.study.spec`: the specification (a TOML file or a mapping): a base
  scenario, grid dimensions and seeded random dimensions; each case is a resolved
  configuration, identified by its hash.
* :mod:`pantors.study.engine`: :func:`run` on a local process pool (default), in this
  process (``workers=0``) or on a ``dask.distributed`` cluster (``client=``).
* :mod:`pantors.study.store`: the zarr store that fills case by case; :func:`open`.
* :mod:`pantors.study.plots`: the standard figures.

``pantors study run|status|plot`` is the command line. See docs/studies.md.
"""

from __future__ import annotations

from . import reports
from .engine import StudyRun, compute_case, run
from .errors import (
    StudyError,
    StudySpecError,
    StudyStoreError,
    UnknownDistributionError,
    UnknownStudyKeyError,
)
from .spec import DISTRIBUTIONS, METRICS, Case, StudySpec, case_hash, load_spec
from .store import (
    case_records,
    case_result,
    is_store,
    open_series,
    open_study,
    store_fingerprint,
    summary_counts,
)

#: Read a study store back as an ``xarray.Dataset`` (:func:`open_study`).
open = open_study

__all__ = [
    "DISTRIBUTIONS",
    "METRICS",
    "Case",
    "StudyError",
    "StudyRun",
    "StudySpec",
    "StudySpecError",
    "StudyStoreError",
    "UnknownDistributionError",
    "UnknownStudyKeyError",
    "case_hash",
    "case_records",
    "case_result",
    "compute_case",
    "is_store",
    "load_spec",
    "open",
    "open_series",
    "open_study",
    "reports",
    "run",
    "store_fingerprint",
    "summary_counts",
]
