"""Execution of design points on Dask, with an on-disk results table that makes a study resumable.

Each design point is one Dask task ``evaluate(runner, values, responses)``. Results are appended to
a JSON-lines table (one record a line, flushed and fsync'ed) *as the futures complete*, so a study
killed midway loses only the points in flight; on restart every point whose id is already in the
table is skipped.

Point id: SHA-1 of the runner key and the factor values (``repr`` of the floats, exact), plus the
replicate number when replicates are rerun (``replicates = "rerun"``); with the default
``"reuse"`` identical points (centre replicates) are simulated once — right for deterministic
simulations, whose replicates are identical anyway.

Record: ``{"id", "stage", "values", "status": "ok" | "failed", "responses", "error", "seconds",
"worker", "finished"}``. A failure (an exception in the runner, a non-finite response, a worker
that died) is recorded with its message and does not stop the study; failed points are not rerun
on resume unless ``retry_failed``.

Cluster: ``scheduler=None`` starts a ``distributed.LocalCluster`` sized to the machine
(``n_workers`` = CPU count, one thread each, processes); ``scheduler="tcp://host:port"`` connects
to an existing scheduler with a short timeout (a scheduler that does not answer is a
:class:`UserError`); ``scheduler="serial"`` runs in this process (no Dask; for debugging).
"""
from __future__ import annotations

import contextlib
import hashlib
import json
import os
import socket
import time
import traceback
from datetime import datetime, timezone
from pathlib import Path

from spgfem.errors import UserError
from spgfem.interrupts import Interrupted, interrupt_signal_of

from .runners import finite_responses

CONNECT_TIMEOUT_S = 5.0


def point_id(runner_key: str, values: dict, replicate: int = 0) -> str:
    items = sorted((k, repr(float(v))) for k, v in values.items())
    h = hashlib.sha1(f"{runner_key}|{items}|{replicate}".encode()).hexdigest()
    return h[:16]


class ResultsTable:
    """JSON-lines table of point records (module docstring)."""

    def __init__(self, path):
        self.path = Path(path)

    def load(self) -> dict[str, dict]:
        """id → last record for that id. A torn last line (killed mid-write) is ignored."""
        out = {}
        if not self.path.exists():
            return out
        for line in self.path.read_text().splitlines():
            line = line.strip()
            if not line:
                continue
            try:
                rec = json.loads(line)
            except json.JSONDecodeError:
                continue
            out[rec["id"]] = rec
        return out

    def append(self, rec: dict) -> None:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        with open(self.path, "a") as fh:
            fh.write(json.dumps(rec, default=float) + "\n")
            fh.flush()
            os.fsync(fh.fileno())


def evaluate(runner, values: dict, responses: list[str]) -> dict:
    """Run one point; never raises for a runner failure (the message is returned)."""
    t0 = time.perf_counter()
    rec = {"values": dict(values), "worker": f"{socket.gethostname()}:{os.getpid()}"}
    try:
        rec["responses"] = finite_responses(runner(values), responses)
        rec["status"] = "ok"
        rec["error"] = ""
    except Exception as exc:  # recorded, the study goes on (unless a signal came meanwhile)
        sig = interrupt_signal_of(exc)
        if sig is not None:
            raise Interrupted(sig) from exc
        tb = traceback.format_exc(limit=4).strip().splitlines()
        rec["responses"] = {}
        rec["status"] = "failed"
        rec["error"] = f"{type(exc).__name__}: {exc}" + (f" [{tb[-3].strip()}]" if len(tb) >= 3 else "")
    rec["seconds"] = time.perf_counter() - t0
    return rec


@contextlib.contextmanager
def dask_client(scheduler: str | None = None, n_workers: int | None = None,
                timeout: float = CONNECT_TIMEOUT_S):
    """A ``distributed.Client``: to ``scheduler`` (address) or to a new LocalCluster."""
    from distributed import Client, LocalCluster

    if scheduler:
        try:
            client = Client(scheduler, timeout=f"{timeout}s", set_as_default=False)
        except (OSError, TimeoutError, ValueError) as exc:
            raise UserError(f"scheduler {scheduler!r} did not answer within {timeout:g} s "
                            f"({type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''})") from None
        try:
            yield client
        finally:
            client.close()
        return
    n = int(n_workers) if n_workers else (os.cpu_count() or 1)
    if n < 1:
        raise UserError(f"workers = {n} must be >= 1")
    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None,
                           silence_logs=40)
    client = Client(cluster, set_as_default=False)
    try:
        yield client
    finally:
        client.close()
        cluster.close()


class LazyClient:
    """A Dask client opened (into ``stack``, a ``contextlib.ExitStack``) on first use, so that a
    finished study that is rerun starts no cluster."""

    def __init__(self, stack, scheduler=None, n_workers=None):
        self.stack, self.scheduler, self.n_workers, self.client = stack, scheduler, n_workers, None

    def get(self):
        if self.client is None:
            self.client = self.stack.enter_context(dask_client(self.scheduler, self.n_workers))
        return self.client


def run_points(points: list[dict], runner, responses: list[str], table, *, stage: str = "",
               client=None, scheduler: str | None = None, n_workers: int | None = None,
               replicates: str = "reuse", retry_failed: bool = False, progress: bool = True,
               on_result=None) -> list[dict]:
    """Evaluate ``points`` (list of {dotted name: value}); returns one record per point, in order.

    Points already in ``table`` (a :class:`ResultsTable` or a path) are not rerun. ``client``: an
    open Dask client to reuse; otherwise one is opened from ``scheduler``/``n_workers`` for this call.
    ``on_result(record)`` is called after each record is written.
    """
    if replicates not in ("reuse", "rerun"):
        raise UserError(f"replicates = {replicates!r}; allowed: 'reuse', 'rerun'")
    table = table if isinstance(table, ResultsTable) else ResultsTable(table)
    done = table.load()
    seen: dict[str, int] = {}
    ids = []
    for p in points:
        base = point_id(runner.key, p, 0)
        rep = seen.get(base, 0)
        seen[base] = rep + 1
        ids.append(point_id(runner.key, p, rep) if replicates == "rerun" else base)
    todo = {}
    for pid, p in zip(ids, points):
        r = done.get(pid)
        if r is not None and (r["status"] == "ok" or not retry_failed):
            continue
        todo.setdefault(pid, p)
    if todo:
        bar = None
        if progress:
            from tqdm.auto import tqdm

            bar = tqdm(total=len(todo), desc=f"calibrate {stage}".strip(), unit="pt", leave=False)

        def record(pid, rec):
            rec.update(id=pid, stage=stage, finished=datetime.now(timezone.utc).isoformat(timespec="seconds"))
            table.append(rec)
            done[pid] = rec
            if bar is not None:
                bar.update(1)
            if on_result is not None:
                on_result(rec)

        try:
            if scheduler == "serial" and client is None:
                for pid, p in todo.items():
                    record(pid, evaluate(runner, p, responses))
            else:
                if isinstance(client, LazyClient):
                    client = client.get()
                ctx = contextlib.nullcontext(client) if client is not None else dask_client(scheduler, n_workers)
                with ctx as cl:
                    _submit_all(cl, todo, runner, responses, record)
        finally:
            if bar is not None:
                bar.close()
    return [dict(done[pid], values=p) for pid, p in zip(ids, points)]


def _submit_all(client, todo, runner, responses, record):
    from distributed import as_completed

    futs = {}
    for pid, p in todo.items():
        f = client.submit(evaluate, runner, p, responses, key=f"spgfem-point-{pid}-{time.time_ns()}", pure=False)
        futs[f] = pid
    for fut in as_completed(list(futs), loop=client.loop):
        pid = futs[fut]
        try:
            rec = fut.result()
        except Exception as exc:  # the task itself failed: worker died (KilledWorker), unpicklable, ...
            rec = {"values": todo[pid], "responses": {}, "status": "failed", "seconds": None, "worker": "",
                   "error": f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}"}
        record(pid, rec)
