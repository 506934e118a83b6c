"""The study store: a zarr group that fills case by case, and :func:`open_study`.

Layout of ``results.zarr/`` (a zarr group, format 3 with zarr-python 3):

* ``values``: one float64 array over the study's axes and a last axis ``field``: the
  metrics (:data:`pantors.study.spec.METRICS`) and ``status`` (0: not run, 1: done,
  2: failed). One chunk per case, so that writing a case is one small write that touches
  only its own chunk file; :func:`open_study` makes one variable of each field;
* the axis coordinates; text coordinates (``control.kind``, the labels of a cases axis)
  are stored as integer positions with the labels in the attribute ``pantors_labels``;
  the drawn values of every random dimension as a coordinate named by its key;
* ``study/cases/<hash>.json``: the record of each finished case (resolved configuration,
  warnings, error, metrics, wall time, worker), written atomically after its metrics: a
  case whose record exists is finished, and a rerun skips it;
* ``study/log.txt``: one line per case (and per run start and end);
* ``series/<hash>/<channel>``: the chosen time-series channels of a case (and ``time``),
  when the specification asks for ``channels``;
* the root attribute ``pantors_study``: the format, the normalised specification, its
  fingerprint and the pantors version.

Only the client process writes, one case at a time; an interrupt (Ctrl-C) is held back
while a case is being written, so the store stays consistent at any moment.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import signal
import threading
import time
import warnings
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .errors import StudyStoreError
from .spec import METRICS, Case, StudySpec

__all__ = [
    "STORE_FORMAT",
    "StudyStore",
    "case_records",
    "case_result",
    "is_store",
    "open_series",
    "open_study",
    "store_fingerprint",
]

STORE_FORMAT = "pantors-study-store/1"
_ATTR = "pantors_study"
_LABELS = "pantors_labels"
STATUS_PENDING, STATUS_DONE, STATUS_FAILED = 0, 1, 2
#: The fields of the ``values`` array, in order.
FIELDS: tuple[str, ...] = (*METRICS, "status")


@contextlib.contextmanager
def _quiet() -> Iterator[None]:
    """Silence zarr's notes about the store's own (non-zarr) record files."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*not recognized as a component.*")
        warnings.filterwarnings("ignore", message=".*[Cc]onsolidated metadata.*")
        yield


def _root_attrs(path: Path) -> dict[str, Any] | None:
    for name in ("zarr.json", ".zattrs"):
        meta = path / name
        if meta.is_file():
            try:
                doc = json.loads(meta.read_text(encoding="utf-8"))
            except (OSError, ValueError):
                return None
            attrs = doc.get("attributes", {}) if name == "zarr.json" else doc
            text = attrs.get(_ATTR)
            if not isinstance(text, str):
                return None
            try:
                info = json.loads(text)
            except ValueError:
                return None
            return info if info.get("format") == STORE_FORMAT else None
    return None


def is_store(path: str | os.PathLike[str]) -> bool:
    """True when ``path`` is a pantors study store."""
    return _root_attrs(Path(path)) is not None


def _atomic_write(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)


@contextlib.contextmanager
def deferred_interrupt() -> Iterator[None]:
    """Hold back SIGINT (Ctrl-C) for the duration of the block, then deliver it."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    received: list[Any] = []
    try:
        previous = signal.signal(signal.SIGINT, lambda sig, frame: received.append(sig))
    except ValueError:  # pragma: no cover - not in the main thread of the interpreter
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
        if received:
            raise KeyboardInterrupt


class StudyStore:
    """A study store on disk (create or reopen it with :meth:`prepare`)."""

    def __init__(self, path: Path, info: Mapping[str, Any]) -> None:
        self.path = path
        self.info = dict(info)
        self.dims: list[str] = [a["name"] for a in info["axes"]]
        self._arrays: dict[str, Any] | None = None
        self._log: Any = None

    # -- creation -----------------------------------------------------------------------

    @classmethod
    def prepare(cls, path: str | os.PathLike[str], spec: StudySpec) -> StudyStore:
        """Create the store for ``spec``, or reopen it when it is that study's store.

        Raises:
            StudyStoreError: the path exists and is not a study store (nor an empty
                folder), or it is the store of a different study.
        """
        path = Path(path)
        if path.exists():
            info = _root_attrs(path)
            if info is None:
                if path.is_dir() and not any(path.iterdir()):
                    path.rmdir()
                else:
                    raise StudyStoreError(
                        f"output path {str(path)!r} exists and is not a study store: choose "
                        "a new path, or remove it",
                        "out",
                        str(path),
                        "a new path or an existing study store",
                    )
            elif info.get("fingerprint") != spec.fingerprint():
                raise StudyStoreError(
                    f"output path {str(path)!r} is the store of a different study (another "
                    f"specification or pantors version: store {info.get('version')!r}, "
                    f"this one {spec.version!r}): choose a new path to run this one",
                    "out",
                    str(path),
                    "the store of the same study, or a new path",
                )
            else:
                return cls(path, info)
        info = cls._create(path, spec)
        return cls(path, info)

    @staticmethod
    def _create(path: Path, spec: StudySpec) -> dict[str, Any]:
        import xarray as xr
        import zarr

        axes = spec.axes
        dims = [a.name for a in axes]
        shape = spec.shape
        coords: dict[str, Any] = {}
        for axis in axes:
            values = list(axis.coords)
            if values and isinstance(values[0], str):
                coords[axis.name] = xr.Variable(
                    (axis.name,), np.arange(len(values)), {_LABELS: json.dumps(values)}
                )
            else:
                coords[axis.name] = xr.Variable((axis.name,), np.asarray(values))
        for key, values in spec.samples().items():
            dim = next(d for d in spec.random if d.key == key)
            attrs = {
                "distribution": dim.distribution,
                **{k: v for k, v in dim.params.items()},
                "relative": int(dim.relative),
            }
            coords[key] = xr.Variable((dim.axis,), np.asarray(values), attrs)
        template = np.full((*shape, len(FIELDS)), np.nan)
        template[..., -1] = STATUS_PENDING
        coords["field"] = xr.Variable(
            ("field",), np.arange(len(FIELDS)), {_LABELS: json.dumps(list(FIELDS))}
        )
        units = {name: unit for name, (unit, _) in METRICS.items()}
        data = {
            "values": xr.Variable(
                (*dims, "field"),
                template,
                {"units": json.dumps(units), "long_name": "metrics and status of each case"},
            )
        }
        info = {
            "format": STORE_FORMAT,
            "version": spec.version,
            "fingerprint": spec.fingerprint(),
            "spec": spec.to_dict(),
            "axes": [{"name": a.name, "kind": a.kind, "size": a.size} for a in axes],
            "metrics": list(METRICS),
            "channels": list(spec.channels),
        }
        ds = xr.Dataset(data, coords=coords, attrs={_ATTR: json.dumps(info)})
        encoding: dict[str, Any] = {"values": {"chunks": (*(1,) * len(dims), len(FIELDS))}}
        with _quiet():
            ds.to_zarr(path, mode="w-", encoding=encoding, consolidated=False)
            root = zarr.open_group(str(path), mode="r+")
            root.create_group("study")
            if spec.channels:
                root.create_group("series")
        (path / "study" / "cases").mkdir(parents=True, exist_ok=True)
        return info

    # -- records ------------------------------------------------------------------------

    @property
    def cases_dir(self) -> Path:
        return self.path / "study" / "cases"

    def finished(self) -> dict[str, dict[str, Any]]:
        """The records of the finished cases, by case hash."""
        out: dict[str, dict[str, Any]] = {}
        if not self.cases_dir.is_dir():
            return out
        for entry in self.cases_dir.glob("*.json"):
            try:
                record = json.loads(entry.read_text(encoding="utf-8"))
            except (OSError, ValueError):
                continue  # an unfinished write: the case counts as not done
            if isinstance(record, dict) and record.get("hash") == entry.stem:
                out[entry.stem] = record
        return out

    def _open_arrays(self) -> dict[str, Any]:
        if self._arrays is None:
            import zarr

            with _quiet():
                root = zarr.open_group(str(self.path), mode="r+")
                self._arrays = {"values": root["values"]}
        return self._arrays

    def write(self, cases: Sequence[Case], record: Mapping[str, Any]) -> None:
        """Write one finished case (its metrics into every cell that has its
        configuration, its series, then its record)."""
        arrays = self._open_arrays()
        metrics = record.get("metrics") or {}
        failed = record.get("status") != "done"
        row = np.array(
            [np.nan if metrics.get(name) is None else float(metrics[name]) for name in METRICS]
            + [STATUS_FAILED if failed else STATUS_DONE],
            dtype=np.float64,
        )
        with deferred_interrupt():
            for case in cases:
                arrays["values"][(*case.index, slice(None))] = row
            series = record.get("series")
            if series:
                self._write_series(record["hash"], series)
            stored = {k: v for k, v in record.items() if k != "series"}
            stored["cells"] = [dict(c.coords) for c in cases]
            stored["index"] = [list(c.index) for c in cases]
            _atomic_write(
                self.cases_dir / f"{record['hash']}.json",
                json.dumps(stored, indent=1, allow_nan=True),
            )

    def _write_series(self, case_id: str, series: Mapping[str, Any]) -> None:
        import zarr

        with _quiet():
            root = zarr.open_group(str(self.path), mode="r+")
            group = root.require_group("series").require_group(case_id)
            for name, values in series.items():
                array = np.ascontiguousarray(values, dtype=np.float64)
                create = getattr(group, "create_array", None) or group.create_dataset
                target = create(
                    name,
                    shape=array.shape,
                    dtype="float64",
                    chunks=array.shape or (1,),
                    overwrite=True,
                )
                target[...] = array
                target.attrs["dims"] = ["time"] if array.ndim == 1 else ["time", f"{name}_index"]

    # -- log ----------------------------------------------------------------------------

    def log(self, text: str) -> None:
        """Append one line to ``study/log.txt`` (flushed at once)."""
        if self._log is None:
            self._log = (self.path / "study" / "log.txt").open("a", encoding="utf-8")
        stamp = time.strftime("%Y-%m-%dT%H:%M:%S", time.gmtime())
        self._log.write(f"{stamp}Z {text}\n")
        self._log.flush()

    def close(self) -> None:
        if self._log is not None:
            self._log.close()
            self._log = None


def _info(path: Path) -> dict[str, Any]:
    info = _root_attrs(path)
    if info is None:
        raise StudyStoreError(
            f"{str(path)!r} is not a study store (run `pantors study run SPEC --out {path}` first)",
            "path",
            str(path),
            "a study store",
        )
    return info


def store_fingerprint(path: str | os.PathLike[str]) -> str | None:
    """The fingerprint of the study whose store ``path`` is
    (:meth:`~pantors.study.spec.StudySpec.fingerprint`), or None when it is no store."""
    info = _root_attrs(Path(path))
    return None if info is None else str(info.get("fingerprint"))


def case_records(path: str | os.PathLike[str]) -> dict[str, dict[str, Any]]:
    """The records of the finished cases of a store, by case hash.

    Each is the record of :func:`pantors.study.compute_case` as stored (without the time
    series), with the case's ``config``, its ``cells`` (coordinates) and ``index``.
    """
    path = Path(path)
    return StudyStore(path, _info(path)).finished()


def case_result(path: str | os.PathLike[str], case: str | Mapping[str, Any]) -> Any:
    """One finished case of a store as a :class:`pantors.CaseResult`.

    Its channels are the stored series (``time`` and the specification's ``channels``);
    its metadata the case's resolved configuration, warnings, solver statistics, wall
    time and support and holder positions, from the case's record. Enough for
    :func:`pantors.plotting.plot_contact_forces` and :func:`pantors.end_zones` when the
    channels include ``contact_force`` and ``contact_position``.

    ``case``: a case hash, or a mapping of axis -> coordinate value as for
    :func:`open_series`.

    Raises:
        StudyStoreError: the store keeps no series, or the case has none (not run yet).
    """
    from ..result import CaseResult

    path = Path(path)
    series = open_series(path, case)
    if isinstance(case, Mapping):
        case = str(open_study(path)["case_hash"].sel(dict(case)).item())
    record = case_records(path).get(case)
    if record is None:  # pragma: no cover - a case with series always has a record
        raise StudyStoreError(
            f"no record of case {case!r} in {str(path)!r}",
            "case",
            repr(case),
            "the hash of a finished case",
        )
    channels = {"time": series["time"].values}
    channels.update({name: series[name].values for name in series.data_vars})
    metadata = {
        "resolved": record.get("config", {}),
        "warnings": list(record.get("warnings", [])),
        "stats": dict(record.get("stats", {})),
        "wall_time": record.get("run_wall_time", float("nan")),
        "support_positions": list(record.get("support_positions", [])),
        "holder_positions": list(record.get("holder_positions", [])),
        "version": record.get("version", ""),
    }
    return CaseResult(channels, metadata)


def open_study(path: str | os.PathLike[str]) -> Any:
    """Read a study store back as an ``xarray.Dataset``.

    One dimension per grid or random axis, one variable per metric, ``status`` (0: not
    run, 1: done, 2: failed) and, per case, ``case_hash``, ``config`` (the resolved
    configuration as JSON), ``warnings`` (a JSON list) and ``error`` (text, "" when none).
    Text coordinates get their labels back. Cases not run yet are NaN with status 0.
    """
    import xarray as xr

    path = Path(path)
    info = _info(path)
    with _quiet():
        ds = xr.open_zarr(path, consolidated=False).load()
    values = ds["values"]
    units = json.loads(values.attrs.get("units", "{}"))
    # The fields by the names the store was written with (a store of an older metric set
    # reads back with its own variables, not shifted onto this version's names).
    stored = ds["field"].attrs.get(_LABELS) if "field" in ds.coords else None
    fields = json.loads(stored) if stored else list(FIELDS)
    split = {}
    for j, name in enumerate(fields):
        column = values.isel(field=j, drop=True)
        if name == "status":
            split[name] = column.astype(np.int8).assign_attrs(
                long_name="0: not run, 1: done, 2: failed"
            )
        else:
            meaning = METRICS[name][1] if name in METRICS else ""
            split[name] = column.assign_attrs(units=units.get(name, ""), long_name=meaning)
    ds = xr.Dataset(split, coords={k: v for k, v in ds.coords.items() if k != "field"})
    for name in list(ds.coords):
        labels = ds[name].attrs.get(_LABELS)
        if labels is not None:
            values = json.loads(labels)
            attrs = {k: v for k, v in ds[name].attrs.items() if k != _LABELS}
            ds = ds.assign_coords({name: (ds[name].dims, np.asarray(values, dtype=object), attrs)})
    dims = [a["name"] for a in info["axes"]]
    shape = tuple(int(a["size"]) for a in info["axes"])
    text = {
        k: np.full(shape, "", dtype=object) for k in ("case_hash", "config", "warnings", "error")
    }
    store = StudyStore(path, info)
    for case_id, record in store.finished().items():
        for index in record.get("index", []):
            cell = tuple(int(i) for i in index)
            text["case_hash"][cell] = case_id
            text["config"][cell] = json.dumps(record.get("config", {}), sort_keys=True)
            text["warnings"][cell] = json.dumps(record.get("warnings", []))
            text["error"][cell] = record.get("error", "")
    for name, values in text.items():
        ds[name] = (dims, values)
    ds.attrs = {
        "pantors_study_format": info["format"],
        "pantors_version": info["version"],
        "fingerprint": info["fingerprint"],
        "spec": json.dumps(info["spec"]),
    }
    return ds


def open_series(path: str | os.PathLike[str], case: str | Mapping[str, Any]) -> Any:
    """The stored time series of one case as an ``xarray.Dataset``.

    ``case`` is a case hash, or a mapping of axis -> coordinate value (``{"speed_kmh":
    300, "sample": 4}``) that selects one cell.
    """
    import xarray as xr

    path = Path(path)
    info = _info(path)
    if not info.get("channels"):
        raise StudyStoreError(
            f"study store {str(path)!r} keeps no time series (its specification has no channels)",
            "channels",
            "[]",
            "a specification with channels = [...]",
        )
    if isinstance(case, Mapping):
        ds = open_study(path)
        cell = ds["case_hash"].sel(dict(case))
        if cell.ndim != 0:
            raise StudyStoreError(
                f"the selection {dict(case)!r} picks {cell.size} cases, not one: give a "
                f"coordinate for each of {', '.join(ds['case_hash'].dims)}",
                "case",
                repr(dict(case)),
                "one coordinate per axis",
            )
        case = str(cell.item())
    if not case or not (path / "series" / case).is_dir():
        raise StudyStoreError(
            f"no time series stored for case {case!r} (not run yet?)",
            "case",
            repr(case),
            "the hash of a finished case",
        )
    import zarr

    with _quiet():
        group = zarr.open_group(str(path / "series" / case), mode="r")
        arrays = {name: group[name] for name in sorted(group.array_keys())}
        data = {
            name: (tuple(a.attrs.get("dims", ["time"])), np.asarray(a[...]))
            for name, a in arrays.items()
            if name != "time"
        }
        time_ = np.asarray(arrays["time"][...])
    return xr.Dataset(data, coords={"time": ("time", time_, {"units": "s"})})


def summary_counts(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Counts of a store: cells, done, failed, not run, and the total wall time."""
    path = Path(path)
    info = _info(path)
    store = StudyStore(path, info)
    records = store.finished()
    cells = math.prod(int(a["size"]) for a in info["axes"])
    done_cells = failed_cells = 0
    wall = 0.0
    for record in records.values():
        n = len(record.get("index", []))
        if record.get("status") == "done":
            done_cells += n
        else:
            failed_cells += n
        wall += float(record.get("wall_time") or 0.0)
    return {
        "path": str(path),
        "name": info["spec"].get("name", ""),
        "version": info["version"],
        "axes": info["axes"],
        "cells": cells,
        "done": done_cells,
        "failed": failed_cells,
        "pending": cells - done_cells - failed_cells,
        "unique_finished": len(records),
        "wall_time": wall,
    }
