"""The result of one simulated case, and its storage as ``.npz`` or ``.csv`` + ``.json``.

A :class:`CaseResult` holds every recorded channel as a float64 numpy array and the
metadata of the run: the resolved parameters, the solver statistics, the wall time, the
warnings and the package version. Channels on the output grid have the length of
``time``; ``pantograph_displacement``, ``support_displacement``, ``holder_displacement``
and ``holder_force`` are 2-D (one column per mass, support, holder); ``step_time`` and
``step_newton_iterations`` have one entry per time step.

Storage:

* ``.npz``: every array under its own name plus the metadata as JSON text under
  ``__pantors_metadata__``; :meth:`CaseResult.load` restores it bit for bit.
* ``.csv``: the output-grid channels as columns (``time`` first; a 2-D channel
  ``name`` becomes ``name_0``, ``name_1``, ...), the per-step arrays in a sibling
  ``<stem>_steps.csv``, and the metadata in a sibling ``<stem>.json``. Numbers are
  written with 17 significant digits, so a round trip is exact too.

Saving never overwrites an existing file unless ``overwrite=True`` and never writes
through a symlink (see :mod:`pantors._io`). Loading accepts only what :meth:`CaseResult.save`
writes: real-valued channels, no pickled objects, at most :data:`MAX_RESULT_BYTES` of
arrays once expanded; anything else, a missing, damaged or foreign file included, raises
:class:`~pantors.errors.ResultFileError` naming the file and what is wrong.
"""

from __future__ import annotations

import io
import json
import os
import zipfile
import zlib
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from . import _io
from .errors import ConfigError, ResultFileError

__all__ = ["MAX_RESULT_BYTES", "CaseResult"]

#: Largest size of a result's arrays once expanded (and of its CSV/JSON text), bytes,
#: that :meth:`CaseResult.load` accepts by default (its ``max_bytes`` changes it).
MAX_RESULT_BYTES = 512 * 2**20
#: Largest number of arrays in a result file.
_MAX_MEMBERS = 10_000
_SUFFIXES = (".npz", ".csv")

FloatArray = NDArray[np.float64]

_META_KEY = "__pantors_metadata__"
_CSV_FORMAT = "pantors-csv/1"
_NPZ_FORMAT = "pantors-npz/1"


class CaseResult:
    """Recorded channels and metadata of one run.

    Channels are available as ``result.channels[name]``, ``result[name]`` and, for
    convenience, as attributes (``result.contact_force``).

    Attributes:
        channels: name -> float64 array.
        metadata: everything else the core reported (``resolved``, ``stats``,
            ``warnings``, ``wall_time``, ``wave_speed``, ``support_positions``,
            ``holder_positions``, ``n_dofs``, ``version``).
    """

    __slots__ = ("channels", "metadata")

    channels: dict[str, FloatArray]
    metadata: dict[str, Any]

    def __init__(self, channels: Mapping[str, Any], metadata: Mapping[str, Any]) -> None:
        self.channels = {
            name: np.asarray(value, dtype=np.float64) for name, value in channels.items()
        }
        self.metadata = dict(metadata)
        if "time" not in self.channels:
            raise ConfigError(
                "a CaseResult needs a 'time' channel", "channels", "", "a 'time' channel"
            )

    # -- channels -----------------------------------------------------------------------

    def __getattr__(self, name: str) -> FloatArray:
        # Only called when normal lookup fails: look the name up among the channels.
        try:
            channels = object.__getattribute__(self, "channels")
        except AttributeError:
            raise AttributeError(name) from None
        try:
            return channels[name]
        except KeyError:
            raise AttributeError(
                f"CaseResult has no attribute or channel {name!r}; channels: "
                + ", ".join(sorted(channels))
            ) from None

    def __getitem__(self, name: str) -> FloatArray:
        return self.channels[name]

    def __contains__(self, name: object) -> bool:
        return name in self.channels

    def __iter__(self) -> Iterator[str]:
        return iter(self.channels)

    def __dir__(self) -> list[str]:
        return sorted(set(super().__dir__()) | set(self.channels))

    def __repr__(self) -> str:
        n = len(self.time)
        span = f"{self.time[0]:.3f}-{self.time[-1]:.3f} s" if n else "empty"
        return (
            f"CaseResult(speed_kmh={self.speed_kmh:g}, control={self.control!r}, "
            f"{n} samples, {span}, {len(self.channels)} channels)"
        )

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, CaseResult):
            return NotImplemented
        if self.channels.keys() != other.channels.keys() or self.metadata != other.metadata:
            return False
        return all(
            np.array_equal(self.channels[k], other.channels[k], equal_nan=True)
            for k in self.channels
        )

    __hash__ = None  # type: ignore[assignment]

    @property
    def time(self) -> FloatArray:
        """Output times, s."""
        return self.channels["time"]

    # -- metadata -----------------------------------------------------------------------

    @property
    def params(self) -> dict[str, Any]:
        """The resolved configuration of the run (every default filled in)."""
        return self.metadata.get("resolved", {})

    @property
    def stats(self) -> dict[str, Any]:
        """Solver statistics: steps, Newton iterations, factorizations, ..., and the counts
        of what the solver accepted without meeting its test or did by a fallback:
        ``retried_steps`` (of them ``substepped_steps``), ``unsettled_steps``,
        ``band_fallbacks``, ``static_stagnations`` (each of the last three also raises a
        :class:`~pantors.errors.SolverWarning` subclass). With ``solver.modal``: ``modes``
        (the wire's modes kept) and ``lanczos_steps`` (of their eigen solution); both are 0
        otherwise."""
        return self.metadata.get("stats", {})

    @property
    def wall_time(self) -> float:
        """Wall-clock time of the run, s."""
        return float(self.metadata.get("wall_time", float("nan")))

    @property
    def warnings(self) -> list[str]:
        """Warnings of the run (a supercritical speed, for example)."""
        return list(self.metadata.get("warnings", []))

    @property
    def solver_warnings(self) -> list[dict[str, str]]:
        """The solver's warnings about its own work: ``{"kind", "message"}`` with kind
        ``"unsettled_step"``, ``"solver_fallback"`` or ``"static_stagnation"``."""
        return [dict(w) for w in self.metadata.get("solver_warnings", [])]

    @property
    def version(self) -> str:
        """Version of pantors that produced the result."""
        return str(self.metadata.get("version", "unknown"))

    @property
    def speed_kmh(self) -> float:
        """Train speed, km/h."""
        return float(self.params.get("speed_kmh", float("nan")))

    @property
    def speed(self) -> float:
        """Train speed, m/s."""
        return self.speed_kmh / 3.6

    @property
    def control(self) -> str:
        """Kind of control: ``"none"``, ``"vc"``, ``"transfer_function"``, ``"state_space"``.

        The whole ``[control]`` table is ``result.params["control"]``.
        """
        return str(self.params.get("control", {}).get("kind", "none"))

    @property
    def body_vibration_rms(self) -> dict[str, Any] | None:
        """Stated RMS of a ``psd`` body vibration (``displacement`` m, ``velocity`` m/s,
        ``acceleration`` m/s^2, ``psd_rms``, ``f_min``, ``f_max``, ``lines``); None for the
        other kinds (see :func:`pantors.body_vibration_rms`)."""
        value = self.metadata.get("body_vibration_rms")
        return dict(value) if isinstance(value, Mapping) else None

    @property
    def wave_speed(self) -> float:
        """Wave speed of the contact wire, m/s."""
        return float(self.metadata.get("wave_speed", float("nan")))

    @property
    def support_positions(self) -> FloatArray:
        """Positions of the supports along the line, m."""
        return np.asarray(self.metadata.get("support_positions", []), dtype=np.float64)

    @property
    def holder_positions(self) -> FloatArray:
        """Positions of the holders along the line, m."""
        return np.asarray(self.metadata.get("holder_positions", []), dtype=np.float64)

    @property
    def simulated_time(self) -> float:
        """Simulated time span, s."""
        t = self.time
        return float(t[-1] - t[0]) if len(t) else 0.0

    @property
    def realtime_factor(self) -> float:
        """Wall time divided by simulated time (below 1: faster than real time)."""
        sim = self.simulated_time
        return self.wall_time / sim if sim > 0 else float("nan")

    # -- storage ------------------------------------------------------------------------

    @staticmethod
    def save_paths(path: str | os.PathLike[str]) -> list[Path]:
        """Every file that :meth:`save` may write for ``path``, the main one first.

        ``.npz``: the file alone; ``.csv``: it, ``<stem>.json`` and ``<stem>_steps.csv``
        (the last only when the result has per-step channels).

        Raises:
            OutputFileError: ``path`` ends with neither ``.npz`` nor ``.csv``.
        """
        path = _io.check_suffix(path, _SUFFIXES, "a result")
        if path.suffix.lower() == ".npz":
            return [path]
        return [path, path.with_suffix(".json"), path.with_name(path.stem + "_steps.csv")]

    def save(self, path: str | os.PathLike[str], *, overwrite: bool = False) -> Path:
        """Save to ``.npz`` or ``.csv`` (chosen by the suffix); return the main path.

        See the module docstring for the layouts and :meth:`write` for every file
        written. Nothing is written when any of the files exists, unless ``overwrite``.

        Raises:
            OutputFileError: a bad suffix, or an existing file without ``overwrite``.
        """
        return self.write(path, overwrite=overwrite)[0]

    def write(self, path: str | os.PathLike[str], *, overwrite: bool = False) -> list[Path]:
        """Save like :meth:`save`; return every file written (CSV: also its siblings)."""
        planned = self.save_paths(path)
        if planned[0].suffix.lower() == ".csv" and not self._groups()[1]:
            planned = planned[:2]  # no per-step channels: no _steps.csv
        _io.plan(planned, overwrite=overwrite)
        if planned[0].suffix.lower() == ".npz":
            self._save_npz(planned[0], overwrite)
        else:
            self._save_csv(planned[0], overwrite)
        return planned

    @classmethod
    def load(cls, path: str | os.PathLike[str], *, max_bytes: int = MAX_RESULT_BYTES) -> CaseResult:
        """Load a result written by :meth:`save` (``.npz``, or ``.csv`` with its ``.json``).

        Args:
            path: the ``.npz`` or ``.csv`` file.
            max_bytes: refuse a file whose arrays (or text) are larger than this once
                expanded (default :data:`MAX_RESULT_BYTES`).

        Raises:
            ResultFileError: the file is missing, damaged, not a pantors result, too large,
                or has a channel that is not real numbers; the message names the file and
                what is missing or wrong.
        """
        path = Path(path)
        suffix = path.suffix.lower()
        if suffix not in _SUFFIXES:
            raise ResultFileError(
                f"cannot load {str(path)!r}: expected a .npz or .csv file",
                str(path),
                "a .npz or .csv file written by CaseResult.save",
            )
        try:
            if suffix == ".npz":
                return cls._load_npz(path, max_bytes)
            return cls._load_csv(path, max_bytes)
        except ResultFileError:
            raise
        except (OSError, EOFError, ValueError, KeyError, TypeError, IndexError) as exc:
            raise _damaged(path, exc) from exc
        except (
            zipfile.BadZipFile,
            zipfile.LargeZipFile,
            zlib.error,
            RecursionError,
            # zipfile: a damaged header can name an unsupported version or compression.
            NotImplementedError,
        ) as exc:
            raise _damaged(path, exc) from exc
        except MemoryError as exc:
            raise _damaged(path, exc, "too large to load") from exc

    def _save_npz(self, path: Path, overwrite: bool) -> None:
        if _META_KEY in self.channels:
            raise ConfigError(
                f"channel name {_META_KEY!r} is reserved", "channels", _META_KEY, "another name"
            )
        meta = json.dumps({"format": _NPZ_FORMAT, "metadata": self.metadata}, allow_nan=True)
        arrays: dict[str, Any] = {**self.channels, _META_KEY: np.array(meta)}
        with _io.written(path, overwrite=overwrite) as tmp, tmp.open("wb") as handle:
            np.savez_compressed(handle, **arrays)

    @classmethod
    def _load_npz(cls, path: Path, max_bytes: int) -> CaseResult:
        arrays = _read_npz(path, max_bytes)
        if _META_KEY not in arrays:
            raise ResultFileError(
                f"{str(path)!r} is not a pantors result: it has no metadata "
                f"(array {_META_KEY!r} missing)",
                str(path),
                "a .npz file written by CaseResult.save",
            )
        text = arrays.pop(_META_KEY)
        if text.dtype.kind != "U" or text.ndim != 0:
            raise ResultFileError(
                f"{str(path)!r}: its metadata {_META_KEY!r} is not JSON text",
                str(path),
                "a .npz file written by CaseResult.save",
            )
        meta = _metadata(path, json.loads(str(text[()])), _NPZ_FORMAT)
        return _result(path, arrays, meta)

    def _groups(self) -> tuple[dict[str, FloatArray], dict[str, FloatArray], dict[str, Any]]:
        """Split the channels into output-grid, per-step and other arrays."""
        n = len(self.time)
        n_steps = len(self.channels["step_time"]) if "step_time" in self.channels else None
        grid: dict[str, FloatArray] = {}
        steps: dict[str, FloatArray] = {}
        other: dict[str, Any] = {}
        for name, array in self.channels.items():
            if array.ndim in (1, 2) and array.shape[0] == n:
                grid[name] = array
            elif array.ndim == 1 and n_steps is not None and array.shape[0] == n_steps:
                steps[name] = array
            else:
                other[name] = {"shape": list(array.shape), "data": array.ravel().tolist()}
        return grid, steps, other

    def _save_csv(self, path: Path, overwrite: bool) -> None:
        grid, steps, other = self._groups()
        shapes = {name: list(array.shape) for name, array in grid.items()}
        steps_path = path.with_name(path.stem + "_steps.csv") if steps else None
        with _io.written(path, overwrite=overwrite) as tmp:
            _write_table(tmp, grid)
        if steps_path is not None:
            with _io.written(steps_path, overwrite=overwrite) as tmp:
                _write_table(tmp, steps)
        sidecar = {
            "format": _CSV_FORMAT,
            "columns": shapes,
            "steps_file": steps_path.name if steps_path is not None else None,
            "steps_columns": list(steps),
            "other_arrays": other,
            "metadata": self.metadata,
        }
        text = json.dumps(sidecar, indent=1)
        _io.write_text(path.with_suffix(".json"), text, overwrite=overwrite)

    @classmethod
    def _load_csv(cls, path: Path, max_bytes: int) -> CaseResult:
        sidecar_path = path.with_suffix(".json")
        if not sidecar_path.is_file():
            raise ResultFileError(
                f"{str(path)!r} has no metadata file {str(sidecar_path)!r} beside it",
                str(path),
                "a .csv file written by CaseResult.save, with its .json beside it",
            )
        sidecar = json.loads(_read_text(sidecar_path, max_bytes))
        if not isinstance(sidecar, dict) or sidecar.get("format") != _CSV_FORMAT:
            raise ResultFileError(
                f"{str(sidecar_path)!r} is not a pantors CSV metadata file (no 'format': "
                f"{_CSV_FORMAT!r})",
                str(sidecar_path),
                "the .json file written by CaseResult.save",
            )
        for key, kind in (("columns", dict), ("metadata", dict), ("steps_columns", list)):
            if not isinstance(sidecar.get(key, [] if kind is list else None), kind):
                raise ResultFileError(
                    f"{str(sidecar_path)!r}: its {key!r} entry is missing or malformed",
                    str(sidecar_path),
                    "the .json file written by CaseResult.save",
                )
        budget = [max_bytes]
        channels = _read_table(path, sidecar["columns"], budget)
        steps_file = sidecar.get("steps_file")
        if steps_file:
            if not isinstance(steps_file, str) or Path(steps_file).name != steps_file:
                raise ResultFileError(
                    f"{str(sidecar_path)!r}: 'steps_file' {steps_file!r} is not a file name "
                    "beside it",
                    str(sidecar_path),
                    "the .json file written by CaseResult.save",
                )
            steps_shapes = {name: [-1] for name in sidecar.get("steps_columns", [])}
            channels.update(_read_table(path.with_name(steps_file), steps_shapes, budget))
        other = sidecar.get("other_arrays", {})
        if not isinstance(other, dict):
            raise ResultFileError(
                f"{str(sidecar_path)!r}: its 'other_arrays' entry is malformed",
                str(sidecar_path),
                "the .json file written by CaseResult.save",
            )
        for name, item in other.items():
            data = np.asarray(item["data"], dtype=np.float64)
            channels[name] = data.reshape([int(n) for n in item["shape"]])
        return _result(path, channels, sidecar["metadata"])


def _columns(grid: Mapping[str, FloatArray]) -> tuple[list[str], list[FloatArray]]:
    names: list[str] = []
    columns: list[FloatArray] = []
    for name, array in grid.items():
        if array.ndim == 1:
            names.append(name)
            columns.append(array)
        else:
            for j in range(array.shape[1]):
                names.append(f"{name}_{j}")
                columns.append(array[:, j])
    return names, columns


def _write_table(path: Path, grid: Mapping[str, FloatArray]) -> None:
    names, columns = _columns(grid)
    table = np.column_stack(columns) if columns else np.empty((0, 0))
    np.savetxt(path, table, fmt="%.17g", delimiter=",", header=",".join(names), comments="")


def _read_table(path: Path, shapes: Mapping[str, Any], budget: list[int]) -> dict[str, FloatArray]:
    text = _read_text(path, budget[0])
    budget[0] -= len(text)
    header, _, body = text.partition("\n")
    names = header.strip().split(",")
    if body.strip():
        data = np.loadtxt(io.StringIO(body), delimiter=",", dtype=np.float64, ndmin=2)
    else:
        data = np.empty((0, len(names)))
    if data.shape[1] != len(names):
        raise ResultFileError(
            f"{str(path)!r}: {data.shape[1]} columns of numbers under {len(names)} names",
            str(path),
            "a .csv file written by CaseResult.save",
        )
    index = {name: j for j, name in enumerate(names)}

    def column(name: str) -> int:
        if name not in index:
            raise ResultFileError(
                f"{str(path)!r} has no column {name!r} (its metadata file lists it)",
                str(path),
                "a .csv file written by CaseResult.save",
            )
        return index[name]

    out: dict[str, FloatArray] = {}
    for name, shape in shapes.items():
        if not isinstance(shape, list) or len(shape) not in (1, 2):
            raise ResultFileError(
                f"{str(path)!r}: the metadata gives channel {name!r} the shape {shape!r}",
                str(path),
                "a 1-D or 2-D channel",
            )
        if len(shape) == 1:
            out[name] = data[:, column(name)].copy()
        else:
            cols = [column(f"{name}_{j}") for j in range(int(shape[1]))]
            out[name] = data[:, cols].copy()
    return out


def _damaged(path: Path, exc: BaseException, what: str = "") -> ResultFileError:
    if isinstance(exc, FileNotFoundError):
        message = f"result file {str(path)!r} does not exist"
    elif isinstance(exc, OSError):
        message = f"cannot read result file {str(path)!r}: {exc.strerror or exc}"
    elif isinstance(exc, KeyError):
        message = f"result file {str(path)!r} is damaged or foreign: {exc} is missing"
    else:
        detail = what or f"{type(exc).__name__}: {exc}"
        message = f"result file {str(path)!r} is damaged or not a pantors result ({detail})"
    return ResultFileError(message, str(path), "a .npz or .csv file written by CaseResult.save")


def _too_large(path: Path, size: int, max_bytes: int) -> ResultFileError:
    return ResultFileError(
        f"result file {str(path)!r} expands to {size:,} bytes, more than the limit of "
        f"{max_bytes:,} bytes (CaseResult.load(..., max_bytes=...) raises it)",
        str(path),
        f"at most {max_bytes:,} bytes once expanded",
    )


def _read_text(path: Path, max_bytes: int) -> str:
    with path.open("rb") as handle:
        data = handle.read(max_bytes + 1)
    if len(data) > max_bytes:
        raise _too_large(path, os.path.getsize(path), max_bytes)
    return data.decode("utf-8")


def _read_npz(path: Path, max_bytes: int) -> dict[str, np.ndarray]:
    """The arrays of an ``.npz`` file, each header checked before its data is read.

    numpy allocates an array from the shape in its header before reading the data, so
    a damaged or hostile header could ask for any amount of memory: the shape and dtype
    are checked here first (real numbers or the metadata text only; no objects).
    """
    arrays: dict[str, np.ndarray] = {}
    total = 0
    with zipfile.ZipFile(path) as archive:
        members = archive.infolist()
        if len(members) > _MAX_MEMBERS:
            raise ResultFileError(
                f"result file {str(path)!r} holds {len(members)} arrays (at most {_MAX_MEMBERS})",
                str(path),
                "a .npz file written by CaseResult.save",
            )
        declared = sum(m.file_size for m in members)
        if declared > max_bytes:
            raise _too_large(path, declared, max_bytes)
        for member in members:
            if not member.filename.endswith(".npy"):
                raise ResultFileError(
                    f"result file {str(path)!r} holds {member.filename!r}, not a .npy array",
                    str(path),
                    "a .npz file written by CaseResult.save",
                )
            name = member.filename[: -len(".npy")]
            with archive.open(member) as handle:
                version = np.lib.format.read_magic(handle)
                if version == (1, 0):
                    shape, _fortran, dtype = np.lib.format.read_array_header_1_0(handle)
                elif version == (2, 0):
                    shape, _fortran, dtype = np.lib.format.read_array_header_2_0(handle)
                else:
                    raise ResultFileError(
                        f"result file {str(path)!r}: array {name!r} has the unsupported .npy "
                        f"format version {version}",
                        str(path),
                        "a .npz file written by CaseResult.save",
                    )
                text_ok = name == _META_KEY and dtype.kind == "U"
                if dtype.hasobject or not (text_ok or dtype.kind in "biuf"):
                    raise ResultFileError(
                        f"result file {str(path)!r}: channel {name!r} has dtype {dtype} "
                        "(a result holds real numbers only; complex, text and objects are "
                        "refused)",
                        str(path),
                        "real-valued channels",
                    )
                size = int(np.prod(shape, dtype=object)) * dtype.itemsize
                total += size
                if total > max_bytes:
                    raise _too_large(path, total, max_bytes)
            with archive.open(member) as handle:
                arrays[name] = np.lib.format.read_array(handle, allow_pickle=False)
    return arrays


def _metadata(path: Path, payload: Any, form: str) -> dict[str, Any]:
    if not isinstance(payload, dict) or payload.get("format") != form:
        raise ResultFileError(
            f"{str(path)!r} is not a pantors result: its metadata has no 'format': {form!r}",
            str(path),
            "a file written by CaseResult.save",
        )
    meta = payload.get("metadata")
    if not isinstance(meta, dict):
        raise ResultFileError(
            f"{str(path)!r}: its metadata has no 'metadata' table",
            str(path),
            "a file written by CaseResult.save",
        )
    return meta


def _result(path: Path, channels: dict[str, Any], meta: Any) -> CaseResult:
    if not isinstance(meta, dict):
        raise ResultFileError(
            f"{str(path)!r}: its metadata is not a table", str(path), "a table of metadata"
        )
    if "time" not in channels:
        raise ResultFileError(
            f"{str(path)!r} has no 'time' channel", str(path), "a result with a 'time' channel"
        )
    for name, array in channels.items():
        if np.asarray(array).dtype.kind not in "biuf":
            raise ResultFileError(
                f"{str(path)!r}: channel {name!r} is not real numbers",
                str(path),
                "real-valued channels",
            )
    return CaseResult(channels, meta)
