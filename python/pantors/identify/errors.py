"""The errors of :mod:`pantors.identify`: bad data, an unfittable model, a failed fit."""

from __future__ import annotations

from typing import TYPE_CHECKING

from ..errors import PantorsError

if TYPE_CHECKING:
    from .result import IdentificationResult


class IdentificationError(PantorsError, ValueError):
    """Identification input or outcome that cannot give a trustworthy model.

    ``name`` is the argument (or CSV column) at fault, ``""`` when not one argument.
    """

    name: str

    def __init__(self, message: str, name: str = "") -> None:
        super().__init__(message, name)
        self.name = name


class DataError(IdentificationError):
    """The measured data are unusable: NaN/inf, too few points, frequencies not strictly
    increasing, mismatched lengths, non-uniform sampling, ..."""


class ModelError(IdentificationError):
    """The model cannot be fitted as asked: no free parameter, a chain outside 1-6
    masses, an unknown excitation/response, a scale the data cannot fix, ..."""


class FitError(IdentificationError):
    """The least-squares fit failed, did not converge, or fits the data poorly.

    ``result`` is the (untrustworthy) :class:`IdentificationResult` when there is one.
    """

    def __init__(
        self, message: str, name: str = "", result: IdentificationResult | None = None
    ) -> None:
        super().__init__(message, name)
        self.result = result
