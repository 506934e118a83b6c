"""The chain model: its parameters, matrices, exact FRF (with dH/dp) and modes.

``n`` masses from the contact strip (index 0) to the frame (index ``n-1``), the
parameter vector ``[m..., k..., c...]``, the names ``m1..mn``, ``k1..kn``, ``c1..cn``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import ModelError

if TYPE_CHECKING:
    from .result import IdentificationResult


FloatArray = NDArray[np.float64]


ComplexArray = NDArray[np.complex128]


def max_masses() -> int:
    """Largest chain: the core's ``MAX_MASSES`` (from its configuration schema)."""
    from .. import config

    return int(config.schema().limits["MAX_MASSES"])


#: Excitations: force on the strip, force on the frame, roof (base) motion.
INPUTS: tuple[str, ...] = ("force_strip", "force_frame", "base")


#: Named responses (a mass index works as well).
OUTPUTS: tuple[str, ...] = ("strip", "head", "frame")


#: Response quantity per unit excitation.
KINDS: tuple[str, ...] = ("receptance", "accelerance")


_UNITS = {"m": "kg", "k": "N/m", "c": "N s/m"}


#: Default starting models: the pantographs of the presets, by number of masses (the
#: paper's Table 2 has 3, the EN 50318 reference pantograph 2).
_TEMPLATE_PRESETS: dict[int, str] = {2: "en50318", 3: "paper2013"}


def _param_names(n: int) -> list[str]:
    return [f"{t}{i + 1}" for t in "mkc" for i in range(n)]


def _unit(name: str) -> str:
    return _UNITS[name[0]]


def _section_vector(section: Mapping[str, Any], where: str) -> tuple[int, FloatArray]:
    """(n, [m..., k..., c...]) from a ``[pantograph]``-like mapping."""
    try:
        parts = [
            np.asarray(section[key], dtype=np.float64).ravel()
            for key in ("masses", "stiffnesses", "dampings")
        ]
    except KeyError as exc:
        raise ModelError(
            f"{where} needs the keys masses, stiffnesses and dampings (missing {exc})", where
        ) from None
    except (TypeError, ValueError) as exc:
        raise ModelError(f"{where}: the values must be lists of numbers ({exc})", where) from None
    n = parts[0].size
    _check_n(n, f"{where}.masses")
    for key, part in zip(("stiffnesses", "dampings"), parts[1:], strict=True):
        if part.size != n:
            raise ModelError(
                f"{where}.{key} has {part.size} values, expected {n} (one per mass)",
                f"{where}.{key}",
            )
    vec = np.concatenate(parts)
    if not np.all(np.isfinite(vec)) or np.any(vec[: 2 * n] <= 0) or np.any(vec[2 * n :] < 0):
        raise ModelError(
            f"{where}: masses and stiffnesses must be finite and > 0, dampings finite and >= 0",
            where,
        )
    return n, vec


def _check_n(n: Any, name: str) -> int:
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or not 1 <= n <= max_masses():
        raise ModelError(
            f"{name} = {n!r} is invalid: the chain model has 1 to {max_masses()} masses", name
        )
    return int(n)


def _params_from(params: Any, where: str = "params") -> tuple[int, FloatArray]:
    """Accept a section mapping, a full configuration, an IdentificationResult or None."""
    from .result import IdentificationResult  # result.py imports this module

    if params is None:
        return 3, _template(3)
    if isinstance(params, IdentificationResult):
        return params.n_masses, params.vector.copy()
    if isinstance(params, Mapping):
        if "pantograph" in params and isinstance(params["pantograph"], Mapping):
            params = params["pantograph"]
        return _section_vector(params, where)
    raise ModelError(
        f"{where} must be a [pantograph] mapping (masses, stiffnesses, dampings), an "
        f"IdentificationResult or None, got {type(params).__name__}",
        where,
    )


def _template(n: int) -> FloatArray:
    if n in _TEMPLATE_PRESETS:
        from .. import config

        p = config.resolve_config(_TEMPLATE_PRESETS[n])["pantograph"]
        return np.concatenate(
            [np.asarray(p[k], dtype=np.float64) for k in ("masses", "stiffnesses", "dampings")]
        )
    # Generic chain: 10 kg masses, springs stiffening towards the strip, a soft frame
    # suspension, light damping.
    m = np.full(n, 10.0)
    k = np.array([2e4 / 2.0**i for i in range(n - 1)] + [600.0])
    c = np.array([10.0] * (n - 1) + [50.0])
    return np.concatenate([m, k, c])


def _matrices(p: FloatArray, n: int) -> tuple[FloatArray, FloatArray, FloatArray]:
    m, k, c = p[:n], p[n : 2 * n], p[2 * n :]
    mass = np.diag(m)
    stiff = np.zeros((n, n))
    damp = np.zeros((n, n))
    for i in range(n):
        if i < n - 1:
            for mat, v in ((stiff, k[i]), (damp, c[i])):
                mat[i, i] += v
                mat[i + 1, i + 1] += v
                mat[i, i + 1] -= v
                mat[i + 1, i] -= v
        else:
            stiff[i, i] += k[i]
            damp[i, i] += c[i]
    return mass, stiff, damp


def _input_index(inp: str, n: int) -> int:
    return 0 if inp == "force_strip" else n - 1


def _output_index(output: str | int, n: int, name: str = "output") -> int:
    if isinstance(output, (int, np.integer)) and not isinstance(output, bool):
        if 0 <= output < n:
            return int(output)
        raise ModelError(
            f"{name} = {output!r} is invalid: a mass index in 0..{n - 1} for {n} masses", name
        )
    if output == "strip":
        return 0
    if output == "frame":
        return n - 1
    if output == "head":
        if n < 3:
            raise ModelError(
                f"{name} = 'head' needs a chain of 3 or more masses (strip, head, frame); "
                f"with {n} masses use 'strip' or 'frame' or an index",
                name,
            )
        return 1
    raise ModelError(
        f"{name} = {output!r} is invalid: one of 'strip', 'head', 'frame' or a mass index",
        name,
    )


def _check_choice(value: Any, choices: Sequence[str], name: str) -> str:
    if not isinstance(value, str) or value not in choices:
        valid = ", ".join(repr(c) for c in choices)
        raise ModelError(f"{name} = {value!r} is invalid: one of {valid}", name)
    return value


def _frf(
    p: FloatArray,
    n: int,
    omega: FloatArray,
    inp: str,
    out: int,
    kind: str,
    jacobian: bool = False,
) -> tuple[ComplexArray, ComplexArray | None]:
    """The chain's FRF at ``omega`` (rad/s) and, optionally, dH/dp (nf x 3n)."""
    mass, stiff, damp = _matrices(p, n)
    w = omega[:, None, None]
    z = stiff[None] - w**2 * mass[None] + 1j * w * damp[None]
    nf = omega.size
    force = np.zeros((nf, n), dtype=np.complex128)
    if inp == "base":
        force[:, n - 1] = p[2 * n - 1] + 1j * omega * p[3 * n - 1]
    else:
        force[:, _input_index(inp, n)] = 1.0
    y = np.linalg.solve(z, force[..., None])[..., 0]
    gain = -(omega**2) if (kind == "accelerance" and inp != "base") else np.ones_like(omega)
    h = gain * y[:, out]
    if not jacobian:
        return h, None
    e_out = np.zeros((nf, n, 1), dtype=np.complex128)
    e_out[:, out, 0] = 1.0
    u = np.linalg.solve(z, e_out)[..., 0]  # Z is symmetric: u = Z^-T e_out
    dh = np.zeros((nf, 3 * n), dtype=np.complex128)
    iw = 1j * omega
    for i in range(n):
        dh[:, i] = omega**2 * u[:, i] * y[:, i]
        # (u_i - u_i+1)(Y_i - Y_i+1) for the spring/damper between masses i and i+1,
        # u_i Y_i for the frame's suspension to the roof.
        du = u[:, i] - u[:, i + 1] if i < n - 1 else u[:, i]
        dy = y[:, i] - y[:, i + 1] if i < n - 1 else y[:, i]
        prod = du * dy
        dh[:, n + i] = -prod
        dh[:, 2 * n + i] = -iw * prod
    if inp == "base":
        dh[:, 2 * n - 1] += u[:, n - 1]
        dh[:, 3 * n - 1] += iw * u[:, n - 1]
    return h, dh * gain[:, None]


def chain_frf(
    params: Mapping[str, Any] | IdentificationResult | None,
    frequencies: ArrayLike,
    *,
    input: str = "force_strip",
    output: str | int = "strip",
    kind: str = "receptance",
) -> ComplexArray:
    """The exact FRF of a chain model at ``frequencies`` (Hz).

    Args:
        params: a ``[pantograph]`` section (masses, stiffnesses, dampings), an
            :class:`IdentificationResult`, or None for the paper's Table 2.
        frequencies: in Hz.
        input, output, kind: as in :func:`fit_pantograph`.
    """
    n, p = _params_from(params)
    _check_choice(input, INPUTS, "input")
    _check_choice(kind, KINDS, "kind")
    out = _output_index(output, n)
    f = np.asarray(frequencies, dtype=np.float64)
    h, _ = _frf(p, n, 2 * np.pi * f.ravel(), input, out, kind)
    return h.reshape(f.shape)


def _state_matrix(p: FloatArray, n: int) -> FloatArray:
    _, stiff, damp = _matrices(p, n)
    minv = np.diag(1.0 / p[:n])
    return np.block([[np.zeros((n, n)), np.eye(n)], [-minv @ stiff, -minv @ damp]])


def _modes(p: FloatArray, n: int) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(natural frequencies Hz, damping ratios, real poles rad/s), by frequency."""
    lam = np.linalg.eigvals(_state_matrix(p, n))
    osc = lam[lam.imag > 1e-9 * np.maximum(1.0, np.abs(lam))]
    real = np.sort(lam[np.abs(lam.imag) <= 1e-9 * np.maximum(1.0, np.abs(lam))].real)
    mag = np.abs(osc)
    order = np.argsort(mag)
    return mag[order] / (2 * np.pi), (-osc.real / mag)[order], real


def chain_modes(
    params: Mapping[str, Any] | IdentificationResult | None,
) -> dict[str, FloatArray]:
    """Natural frequencies (Hz), damping ratios and real poles (rad/s) of a chain.

    These are the eigenvalues of the state matrix ``[[0, I], [-M⁻¹K, -M⁻¹C]]`` with the
    roof held still; overdamped modes appear as real poles.
    """
    n, p = _params_from(params)
    f, z, real = _modes(p, n)
    return {"frequencies_hz": f, "damping_ratios": z, "real_poles": real}


def _frf_unit(inp: str, kind: str) -> str:
    if inp == "base":
        return "-"
    return "m/N" if kind == "receptance" else "m/s^2/N"


def _output_name(out: int, n: int) -> str | int:
    if out == 0:
        return "strip"
    if out == n - 1:
        return "frame"
    if out == 1 and n >= 3:
        return "head"
    return out


def parse_model(text: str | int) -> int:
    """The number of masses of a model name: ``"3mass"``, ``"2-mass"``, ``"3"`` or 3."""
    if isinstance(text, (int, np.integer)) and not isinstance(text, bool):
        return _check_n(int(text), "model")
    value = str(text).strip().lower().replace("-", "").replace("_", "").replace(" ", "")
    for suffix in ("masses", "mass"):
        if value.endswith(suffix):
            value = value[: -len(suffix)]
            break
    if not value.isdigit():
        raise ModelError(
            f"model = {text!r} is invalid: '2mass' or '3mass' (1mass to {max_masses()}mass)",
            "model",
        )
    return _check_n(int(value), "model")


def _section(p: FloatArray, n: int) -> dict[str, list[float]]:
    return {
        "masses": [float(v) for v in p[:n]],
        "stiffnesses": [float(v) for v in p[n : 2 * n]],
        "dampings": [float(v) for v in p[2 * n :]],
    }
