"""Running a study: :func:`run` on a local process pool, in this process, or on Dask.

Executors:

* **local pool** (the default): a :class:`concurrent.futures.ProcessPoolExecutor` with the
  ``spawn`` start method and one process per core. It is chosen over a
  ``dask.distributed.LocalCluster`` because it needs no network ports or scheduler
  process (several users and test runs on one machine do not collide), starts in a
  fraction of a second, and its workers run exactly the same function as a Dask worker.
  ``spawn`` gives each worker a fresh interpreter (no forked state of the client, no
  threads of the core copied mid-flight). Workers ignore SIGINT: Ctrl-C goes to the
  client, which stops the pool. When a worker process dies, the pool is rebuilt and
  the cases that were in flight are submitted again (each at most ``retries`` + 1 times).
* **Dask** (``client=`` a ``dask.distributed.Client``, or ``--scheduler ADDRESS``): each
  case is one task with ``retries``; the scheduler reruns the tasks of a worker that
  dies. The engine never closes a client it was given.
* **serial** (``workers=0``): one case after the other in this process (debugging).

Cases travel to the workers as small dictionaries (the resolved configuration and the
metric settings) and come back as small records (the metrics, warnings and, when the
specification asks for channels, those time series). Only the client writes the store,
one case at a time (:class:`~pantors.study.store.StudyStore`), so an interrupted study
keeps every finished case and the same command skips them when run again.
"""

from __future__ import annotations

import math
import numbers
import os
import signal
import socket
import sys
import time
import warnings
from collections.abc import Callable, Iterable, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .. import _native
from ..config import _value_text
from ..errors import ConfigError, PantorsError
from .errors import StudyError
from .spec import Case, MetricSettings, StudySpec, load_spec, package_version
from .store import StudyStore, open_study

__all__ = ["StudyRun", "compute_case", "run"]

Record = dict[str, Any]


@dataclass
class StudyRun:
    """What :func:`run` did."""

    path: Path
    cells: int
    unique: int
    computed: int = 0
    skipped: int = 0
    failed: int = 0
    wall_time: float = 0.0
    executor: str = ""
    failures: list[str] = field(default_factory=list)

    def dataset(self) -> Any:
        """The results as an ``xarray.Dataset`` (:func:`pantors.study.open`)."""
        return open_study(self.path)


# --------------------------------------------------------------------------------------
# The work of one case (runs in a worker)
# --------------------------------------------------------------------------------------


def _metrics(result: Any, settings: MetricSettings) -> tuple[dict[str, float | None], Record]:
    """The metrics of :data:`~pantors.study.spec.METRICS` and the extras of the record.

    Every value comes from :mod:`pantors.metrics` (:func:`~pantors.metrics.summary`, and
    :func:`~pantors.metrics.cost_function_full` over the end zones of
    :func:`~pantors.sections.end_zones`). The extras: ``section`` (the evaluated section,
    m, None for the whole run), ``cf_phase_values`` (eq. (2) at every phase of its
    sampling grid, N m) and ``aliasing`` (the texts of the AliasingWarnings).
    """
    from ..metrics import _cost_function_full_in_zones, summary
    from ..sections import end_zones

    config = result.params
    f_nominal = settings.f_nominal
    if f_nominal is None:
        f_nominal = float(config["pantograph"]["static_force"])
    s = summary(
        result,
        f_nominal=f_nominal,
        sample_interval=settings.sample_interval,
        section=settings.section,
        lowpass_hz=settings.lowpass_hz,
    )
    section = None if s["section"] is None else (s["section"][0], s["section"][1])
    in_zones = _cost_function_full_in_zones(result, f_nominal, end_zones(result), section)
    metrics = {
        "cf": s["cf"],
        "cf_full": s["cf_full"],
        "cf_phase_min": s["cf_phase_min"],
        "cf_phase_max": s["cf_phase_max"],
        "cf_full_end_zones": in_zones,
        "mean": s["mean"],
        "std": s["std"],
        "max": s["max"],
        "min": s["min"],
        "mean_plus_3sigma": s["mean_plus_3sigma"],
        "mean_minus_3sigma": s["mean_minus_3sigma"],
        "contact_loss": s["contact_loss_ratio"],
        "uplift": s["max_support_uplift"],
        "f_nominal": f_nominal,
    }
    extras = {
        "section": s["section"],
        "cf_phase_values": [float(x) for x in s["cf_phase_values"]],
        "aliasing": list(s["aliasing"]),
    }
    return metrics, extras


def compute_case(payload: Mapping[str, Any]) -> Record:
    """Run one case and evaluate it: the function every worker runs.

    ``payload``: ``{"hash", "config", "metrics", "channels"}`` (plain data). Returns a
    record: ``hash``, ``status`` ("done" or "failed"), ``metrics``, ``warnings``,
    ``error``, ``wall_time`` (of the case: run and metrics, s), ``worker``, ``version``;
    for a case that ran, also ``section``, ``cf_phase_values`` and ``aliasing`` (see
    :func:`_metrics`), ``stats`` (the solver statistics of
    :attr:`pantors.CaseResult.stats`: steps, Newton iterations, ...), ``run_wall_time``
    (the wall time of the run alone, :attr:`pantors.CaseResult.wall_time`, s),
    ``support_positions`` and ``holder_positions`` (m); with channels, ``series``.
    A case whose configuration or run fails (no convergence, ...) comes back as a failed
    record; it does not raise.
    """
    from ..simulation import run_case

    start = time.perf_counter()
    record: Record = {
        "hash": payload["hash"],
        "status": "failed",
        "metrics": None,
        "warnings": [],
        "error": "",
        "version": package_version(),
        "worker": f"{socket.gethostname()}:{os.getpid()}",
    }
    config = dict(payload["config"])
    settings = MetricSettings(
        **{
            **payload["metrics"],
            "section": None
            if payload["metrics"].get("section") is None
            else tuple(payload["metrics"]["section"]),
        }
    )
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            result = run_case(config["speed_kmh"], None, scenario=config)
        record["warnings"] = result.warnings
        record["metrics"], extras = _metrics(result, settings)
        record.update(extras)
        record["stats"] = dict(result.stats)
        record["run_wall_time"] = result.wall_time
        record["support_positions"] = result.support_positions.tolist()
        record["holder_positions"] = result.holder_positions.tolist()
        channels = list(payload.get("channels") or ())
        if channels:
            missing = [c for c in channels if c not in result.channels]
            if missing:
                raise ValueError(
                    f"unknown channel(s) {', '.join(missing)}; the run records: "
                    f"{', '.join(sorted(result.channels))}"
                )
            record["series"] = {"time": result.time, **{c: result[c] for c in channels}}
        record["status"] = "done"
    except (PantorsError, ValueError) as exc:
        record["error"] = f"{type(exc).__name__}: {exc}"
    record["wall_time"] = time.perf_counter() - start
    return record


def _worker_init() -> None:
    # Ctrl-C is the client's to handle: it stops the pool and keeps the finished cases.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    warnings.simplefilter("ignore")


# --------------------------------------------------------------------------------------
# Executors: each yields (payload, record) as cases finish
# --------------------------------------------------------------------------------------


class _Serial:
    name = "serial"

    def results(self, payloads: Sequence[Record]) -> Iterable[tuple[Record, Record]]:
        for payload in payloads:
            yield payload, compute_case(payload)

    def stop(self) -> None:
        pass


class _LocalPool:
    def __init__(self, workers: int, retries: int) -> None:
        self.workers = workers
        self.retries = retries
        self.name = f"local pool ({workers} processes)"
        self.pool: ProcessPoolExecutor | None = None
        self.died: list[str] = []

    def _start(self) -> ProcessPoolExecutor:
        import multiprocessing

        self.pool = ProcessPoolExecutor(
            max_workers=self.workers,
            mp_context=multiprocessing.get_context("spawn"),
            initializer=_worker_init,
        )
        return self.pool

    def results(self, payloads: Sequence[Record]) -> Iterable[tuple[Record, Record]]:
        queue = list(payloads)
        attempts: dict[str, int] = {}
        pool = self._start()
        running: dict[Future[Record], Record] = {}
        while queue or running:
            # keep a few cases queued per worker, not all: a broken pool loses less work
            while queue and len(running) < 2 * self.workers:
                payload = queue.pop(0)
                try:
                    running[pool.submit(compute_case, payload)] = payload
                except BrokenProcessPool:
                    queue.insert(0, payload)
                    break
            done, _ = wait(running, return_when=FIRST_COMPLETED)
            broken: list[Record] = []
            for future in done:
                payload = running.pop(future)
                try:
                    record = future.result()
                except BrokenProcessPool:
                    broken.append(payload)
                    continue
                yield payload, record
            if broken or _is_broken(pool):
                # a worker process died: every case in flight is lost with the pool
                broken += list(running.values())
                running.clear()
                pool.shutdown(wait=False, cancel_futures=True)
                for payload in broken:
                    n = attempts[payload["hash"]] = attempts.get(payload["hash"], 0) + 1
                    if n > self.retries:
                        self.died.append(payload["hash"])
                        yield payload, _died(payload, n)
                    else:
                        queue.insert(0, payload)
                pool = self._start()
        pool.shutdown(wait=True)
        self.pool = None

    def stop(self) -> None:
        pool, self.pool = self.pool, None
        if pool is None:
            return
        processes = list(getattr(pool, "_processes", {}).values())
        pool.shutdown(wait=False, cancel_futures=True)
        for process in processes:  # the cases in flight are not waited for
            if process.is_alive():
                process.terminate()
        for process in processes:
            process.join(timeout=5)


def _is_broken(pool: ProcessPoolExecutor) -> bool:
    return bool(getattr(pool, "_broken", False))


def _died(payload: Record, attempts: int) -> Record:
    return {
        "hash": payload["hash"],
        "status": "failed",
        "metrics": None,
        "warnings": [],
        "error": f"WorkerDied: the worker process died running this case ({attempts} attempts)",
        "version": package_version(),
        "worker": "",
        "wall_time": 0.0,
    }


class _Dask:
    def __init__(self, client: Any, retries: int) -> None:
        self.client = client
        self.retries = retries
        self.futures: list[Any] = []
        self.name = f"dask ({getattr(client.scheduler, 'address', client)})"

    def results(self, payloads: Sequence[Record]) -> Iterable[tuple[Record, Record]]:
        from distributed import as_completed

        owner: dict[str, Record] = {}
        for payload in payloads:
            future = self.client.submit(
                compute_case,
                payload,
                pure=False,
                retries=self.retries,
                key=f"pantors-case-{payload['hash'][:16]}-{os.urandom(4).hex()}",
            )
            owner[future.key] = payload
            self.futures.append(future)
        for future in as_completed(self.futures):
            payload = owner[future.key]
            try:
                record = future.result()
            except Exception as exc:  # an error outside the case's own (e.g. KilledWorker)
                record = {
                    "hash": payload["hash"],
                    "status": "failed",
                    "metrics": None,
                    "warnings": [],
                    "error": f"{type(exc).__name__}: {exc}",
                    "version": package_version(),
                    "worker": "",
                    "wall_time": 0.0,
                }
            future.release()
            yield payload, record
        self.futures = []

    def stop(self) -> None:
        if self.futures:
            self.client.cancel(self.futures)
            self.futures = []


# --------------------------------------------------------------------------------------
# run
# --------------------------------------------------------------------------------------


def check_workers(workers: Any) -> None:
    """Check a ``workers`` argument of :func:`run`: None or an integer >= 0.

    Raises:
        ConfigError: naming ``workers``, its value and the valid range.
    """
    if workers is None:
        return
    if not isinstance(workers, numbers.Integral) or isinstance(workers, bool) or workers < 0:
        text = _value_text(workers)
        raise ConfigError(
            f"workers = {text} is invalid: expected an integer >= 0 (0: in this process), "
            "or None for one process per core",
            "workers",
            text,
            "an integer >= 0, or None",
        )


def run(
    spec: StudySpec | Mapping[str, Any] | str | os.PathLike[str],
    out: str | os.PathLike[str],
    *,
    client: Any = None,
    workers: int | None = None,
    retries: int = 2,
    progress: bool = True,
    retry_failed: bool = False,
    on_case: Callable[[Case, Record], None] | None = None,
    label: str = "pantors study",
) -> StudyRun:
    """Run a study into the zarr store ``out``; resume it when ``out`` is its store.

    Args:
        spec: a TOML file, a mapping of the same form, or a :class:`StudySpec`.
        out: the store (a folder, created; an existing store of the same study resumes).
        client: a ``dask.distributed.Client``: run the cases on its cluster.
        workers: processes of the local pool (default: one per core); 0 runs the cases
            one after the other in this process. Ignored with a client.
        retries: how often a case is resubmitted after its worker died (or its task
            raised outside the case).
        progress: show a tqdm progress bar on stderr.
        retry_failed: run again the cases that failed before (by default a failed case
            counts as finished: the same configuration fails the same way).
        on_case: called in this process after each case is stored.
        label: the text before the progress bar.

    Returns:
        The counts of the run; ``.dataset()`` reads the results.

    Raises:
        StudySpecError, StudyStoreError: (ConfigErrors) before any case runs.
        ConfigError: ``workers`` is not an integer >= 0 (nor None); before the store is
            made.
        KeyboardInterrupt: on Ctrl-C, after the finished cases are stored.
        StudyError: a worker runs another pantors version.
    """
    from tqdm import tqdm

    check_workers(workers)
    parsed = load_spec(spec)
    store = StudyStore.prepare(out, parsed)
    groups = dict(parsed.iter_unique())
    finished = store.finished()
    if retry_failed:
        finished = {h: r for h, r in finished.items() if r.get("status") == "done"}
    todo = [h for h in groups if h not in finished]
    report = StudyRun(store.path, parsed.size, len(groups), skipped=len(groups) - len(todo))
    metric_doc = parsed.metrics.to_dict()
    payloads = [
        {
            "hash": h,
            "config": groups[h][0].config,
            "metrics": metric_doc,
            "channels": list(parsed.channels),
        }
        for h in todo
    ]
    if client is not None:
        executor: Any = _Dask(client, retries)
    elif workers == 0:
        _native.core("run_case_json")
        executor = _Serial()
    else:
        _native.core("run_case_json")  # fail early when the extension is not built
        n = int(workers) if workers is not None else (os.cpu_count() or 1)
        executor = _LocalPool(max(1, min(n, len(todo) or 1)), retries)
    report.executor = executor.name
    store.log(
        f"start: {parsed.size} cells, {len(groups)} distinct cases, {report.skipped} "
        f"finished before, {len(todo)} to run on {executor.name} (pantors {parsed.version})"
    )
    start = time.perf_counter()
    bar = tqdm(
        total=len(groups),
        initial=report.skipped,
        desc=label,
        unit="case",
        disable=not progress,
        file=sys.stderr,
        dynamic_ncols=True,
    )
    try:
        for payload, record in executor.results(payloads):
            if record.get("version") != parsed.version:
                raise StudyError(
                    f"worker {record.get('worker')} runs pantors {record.get('version')}, "
                    f"this client {parsed.version}: install the same version on every "
                    "worker (a case's identity includes the version)"
                )
            record["config"] = payload["config"]
            cases = groups[payload["hash"]]
            store.write(cases, record)
            report.computed += 1
            if record["status"] != "done":
                report.failed += 1
                report.failures.append(f"{cases[0].label()}: {record['error']}")
            done = report.skipped + report.computed
            metrics = record.get("metrics") or {}
            summary = (
                f"cf={metrics['cf']:.6g} std={metrics['std']:.6g}"
                if metrics
                else f"FAILED {record['error']}"
            )
            store.log(
                f"case {done}/{len(groups)} {record['status']} {cases[0].label()} "
                f"hash={payload['hash'][:12]} wall={record.get('wall_time', 0.0):.3f}s "
                f"worker={record.get('worker', '')} {summary}"
            )
            bar.set_postfix_str(cases[0].label(), refresh=False)
            bar.update(1)
            if on_case is not None:
                on_case(cases[0], record)
    except KeyboardInterrupt:
        executor.stop()
        store.log(
            f"interrupted: {report.skipped + report.computed} of {len(groups)} cases "
            "finished; run the same command again to do the rest"
        )
        raise
    except BaseException:
        executor.stop()
        raise
    finally:
        bar.close()
        report.wall_time = time.perf_counter() - start
        store.close()
    store.log(
        f"end: {report.computed} run, {report.skipped} skipped, {report.failed} failed in "
        f"{report.wall_time:.1f} s"
    )
    store.close()
    return report


def cases_per_second(report: StudyRun) -> float:
    """Rate of a run, cases per second of wall time."""
    return report.computed / report.wall_time if report.wall_time > 0 else math.nan
