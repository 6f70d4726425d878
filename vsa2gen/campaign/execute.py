"""Running a campaign's draws on dask.distributed: batches of draws as tasks, gathered as they complete.

`run(spec, draws, scheduler=None)` starts a LocalCluster sized to the machine (one single-threaded
worker process per available core) unless `scheduler` names an existing one (tcp://HOST:PORT;
its workers need only vsa2gen installed). Each task is `evaluate_batch(spec, indices)` over a
contiguous range of draw indices; since a draw depends on (seed, index) alone, the result does not
depend on the batching, the order of completion, the scheduler or the number of workers. Tasks that
raise are retried (RETRIES); a task whose worker dies is rescheduled by the scheduler on another
worker (up to distributed.scheduler.allowed-failures times, 3 by default), so no draw is lost.
Ctrl-C cancels the submitted tasks and raises Cancelled.
"""
from __future__ import annotations

import contextlib
import logging
import os
import re
import signal
import threading
import time
import uuid
from dataclasses import dataclass
from typing import Any, Callable, Iterator

from .evaluate import Spec, evaluate_batch

RETRIES = 3
MAX_BATCH = 25  # draws per task: about 6 s of work, so progress and retries stay fine-grained
_ADDRESS = re.compile(r"^(tcp|tls|inproc|ucx|ws|wss)://[^\s/]+$")

Progress = Callable[[int, int, int], None]
"""progress(draws done, draws in all, draws passed), called once with 0 done when the tasks are
submitted, then once per completed batch."""


class Cancelled(RuntimeError):
    """The campaign was interrupted (Ctrl-C) after `done` of `total` draws."""

    def __init__(self, done: int, total: int):
        self.done, self.total = done, total
        super().__init__(f"cancelled after {done} of {total} draws")


@dataclass(frozen=True)
class Outcome:
    """The records of every draw (by index), the number of workers at the start, wall time [s]."""

    records: list[dict]
    workers: int
    wall_s: float


def batch_size(draws: int) -> int:
    """Draws per task for a campaign of `draws`: a function of the number of draws only (about
    40 tasks, at most MAX_BATCH draws each)."""
    return max(1, min(MAX_BATCH, draws // 40))


def batches(draws: int, size: int, first: int = 0) -> Iterator[tuple[int, ...]]:
    """Contiguous index ranges covering first .. draws-1, `size` draws each (the last one shorter)."""
    for start in range(first, draws, size):
        yield tuple(range(start, min(draws, start + size)))


def local_workers() -> int:
    """The cores this process may run on (the LocalCluster's worker count)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def check_address(address: str) -> str:
    """`address` if it reads PROTOCOL://HOST:PORT, else ValueError."""
    if not isinstance(address, str) or not _ADDRESS.match(address):
        raise ValueError(f"scheduler address {address!r} is invalid: must be PROTOCOL://HOST:PORT, e.g. tcp://127.0.0.1:8786")
    return address


@contextlib.contextmanager
def _sigint_ignored() -> Iterator[None]:
    """SIGINT ignored while the LocalCluster starts its worker processes. A Ctrl-C on a terminal goes
    to the whole process group; the workers inherit the ignored signal from their start, so only this
    process gets it (and cancels the tasks, closes the workers) instead of every worker printing a
    KeyboardInterrupt traceback. The price: a Ctrl-C in the few seconds of the start is lost. Workers
    a nanny restarts later ignore it from their preload (worker_preload)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)


def _client(scheduler: str | None, timeout_s: float) -> tuple[Any, Any]:
    """(Client, the LocalCluster it started or None)."""
    from distributed import Client, LocalCluster

    if scheduler is None:
        with _sigint_ignored():
            # Logs below CRITICAL are silenced: a task's error reaches the campaign as its exception,
            # and closing after Ctrl-C makes busy workers log heartbeat errors that mean nothing.
            cluster = LocalCluster(n_workers=local_workers(), threads_per_worker=1, processes=True,
                                   dashboard_address=None, silence_logs=logging.CRITICAL,
                                   preload=["vsa2gen.campaign.worker_preload"])
        return Client(cluster), cluster
    try:
        client = Client(check_address(scheduler), timeout=f"{timeout_s}s")
    except OSError as e:
        raise ValueError(f"scheduler {scheduler} is not reachable ({e})") from e
    try:
        client.wait_for_workers(1, timeout=timeout_s)
    except TimeoutError as e:
        client.close()
        raise ValueError(f"scheduler {scheduler} has no worker after {timeout_s:g} s: start some with "
                         f"`dask worker {scheduler}`") from e
    return client, None


def run(spec: Spec, draws: int, scheduler: str | None = None, progress: Progress | None = None,
        timeout_s: float = 30.0, start: int = 0) -> Outcome:
    """Evaluate draws start .. draws-1 of `spec` on Dask (module docstring); records sorted by index.
    A campaign in pieces (start > 0) has the draws of the whole: a draw depends on (seed, index) only.

    timeout_s: how long to wait for an external scheduler and its first worker. ValueError for a
    bad `draws` or `start` or an unreachable scheduler; Cancelled on Ctrl-C (the tasks are cancelled first)."""
    if isinstance(draws, bool) or not isinstance(draws, int) or draws < 1:
        raise ValueError(f"draws {draws!r} is invalid: must be an integer >= 1")
    if isinstance(start, bool) or not isinstance(start, int) or not 0 <= start < draws:
        raise ValueError(f"start {start!r} is invalid: must be an integer in [0, {draws - 1}]")
    from distributed import as_completed

    t0 = time.perf_counter()
    client, cluster = _client(scheduler, timeout_s)
    records: list[dict] = []
    passed = 0
    futures = []
    total = draws - start
    try:
        workers = len(client.scheduler_info()["workers"])
        tag = uuid.uuid4().hex[:8]  # tasks of concurrent campaigns on one scheduler never share a key
        try:
            futures = [client.submit(evaluate_batch, spec, idx, key=f"vsa2gen-campaign-{spec.law}-{idx[0]}-{idx[-1]}-{tag}",
                                     retries=RETRIES, pure=False)
                       for idx in batches(draws, batch_size(draws - start), start)]
            if progress is not None:
                progress(0, total, 0)
            for _, batch in as_completed(futures, with_results=True):
                records.extend(batch)
                passed += sum(r["passed"] for r in batch)
                if progress is not None:
                    progress(len(records), total, passed)
        except KeyboardInterrupt:
            client.cancel(futures, force=True)
            raise Cancelled(len(records), total) from None
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    records.sort(key=lambda r: r["index"])
    return Outcome(records, workers, time.perf_counter() - t0)
