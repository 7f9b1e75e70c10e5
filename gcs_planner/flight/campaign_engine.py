"""Running a campaign's runs on Dask distributed: an embedded LocalCluster, or an existing cluster's scheduler.

    run = run_campaign(specs, Engine(workers=2))            # LocalCluster of 2 worker processes, loopback only
    run = run_campaign(specs, Engine(scheduler="tcp://10.0.0.5:8786"))   # started with dask scheduler / worker

Each run is one task (``gcs_planner.flight.campaign.fly_run``), submitted with a key of its own. Every worker
process has one thread: a run's vehicle and its ground station are threads of that process, and two runs would
share its interpreter. A worker plugin (:class:`SolverWarmUp`) loads the solver's kernels once per worker
process, before its first run, including a worker that joins (or is restarted) later. Vehicles bind loopback
ports the system picks, so two runs on one machine never collide.

Faults: a run that fails returns a failed RunResult (the task does not raise). A worker lost mid-run (killed,
crashed, its machine gone) has its runs re-executed elsewhere by the scheduler; a run that has killed
``distributed.scheduler.allowed-failures`` workers, or whose task raised after its ``RETRIES``, is recorded as
failed with the reason. Each run's result is taken once, by its key: the campaign ends with exactly one result
per run. With no worker at all for ``Engine.worker_wait_s`` the campaign stops with a CampaignError.
"""
from __future__ import annotations

import gc
import logging
import os
import time
import uuid
from collections.abc import Callable, Sequence
from contextlib import ExitStack
from dataclasses import dataclass

from distributed import Client, LocalCluster, WorkerPlugin, as_completed
from distributed.scheduler import KilledWorker

from gcs_planner.flight.campaign import CampaignError, CampaignRun, RunResult, RunSpec, fly_run, one_line

RETRIES = 2
"""Dask retries of a run whose task raised (it returns its failures, so this is for what fails around it:
unpickling the task on a broken worker, say)."""
POLL_S = 0.05
"""How often (s) the client looks for finished runs."""
WORKER_CHECK_S = 1.0
"""How often (s) the client asks the scheduler which workers it has."""
PLUGIN_NAME = "wayfinder-solver-warm-up"

OnResult = Callable[[RunResult, int, int], None]
"""Called with each run's result as it arrives, the runs done and the runs in all."""


class SolverWarmUp(WorkerPlugin):
    """Loads the solver's numba kernels when a worker starts (compiled once after installing, then cached), and
    moves what is alive then out of the cyclic garbage collector, so that no run pays for either."""

    def setup(self, worker) -> None:  # noqa: D401 - distributed's API
        from solver import warm_up

        warm_up()
        gc.freeze()


@dataclass(frozen=True)
class Engine:
    """Where the runs run.

    Attributes:
        workers: worker processes of the embedded LocalCluster (None: the machine's cores).
        scheduler: the address of an existing cluster's scheduler (``tcp://HOST:8786``); then ``workers`` is
            not used.
        connect_timeout_s: how long to wait for the scheduler to answer.
        worker_wait_s: how long a campaign waits while its cluster has no worker at all.
    """

    workers: int | None = None
    scheduler: str | None = None
    connect_timeout_s: float = 10.0
    worker_wait_s: float = 60.0

    def __post_init__(self) -> None:
        if self.workers is not None and self.workers < 1:
            raise CampaignError(f"--workers must be at least 1, got {self.workers}")
        if self.workers is not None and self.scheduler is not None:
            raise CampaignError("--workers starts a local cluster; --scheduler uses an existing one: give one")

    @property
    def local_workers(self) -> int:
        """The LocalCluster's worker processes."""
        return self.workers if self.workers is not None else (os.cpu_count() or 1)


def _open_client(engine: Engine, stack: ExitStack) -> tuple[Client, str]:
    """A client of the engine's cluster (closed by ``stack``) and the cluster in words."""
    if engine.scheduler is None:
        cluster = stack.enter_context(LocalCluster(
            n_workers=engine.local_workers, threads_per_worker=1, processes=True, host="127.0.0.1",
            dashboard_address=None, silence_logs=logging.ERROR))
        n = engine.local_workers
        return stack.enter_context(Client(cluster)), f"LocalCluster of {n} worker process{'es' if n > 1 else ''}"
    try:
        client = Client(engine.scheduler, timeout=f"{engine.connect_timeout_s}s")
    except (OSError, TimeoutError, ValueError) as exc:
        raise CampaignError(f"--scheduler {engine.scheduler}: cannot reach the Dask scheduler ({one_line(exc)})") \
            from None
    stack.enter_context(client)
    try:
        client.wait_for_workers(1, timeout=engine.worker_wait_s)
    except TimeoutError:
        raise CampaignError(f"--scheduler {engine.scheduler}: no Dask worker joined within "
                            f"{engine.worker_wait_s:g} s") from None
    return client, f"Dask scheduler {engine.scheduler}"


def _workers(client: Client) -> dict[str, int]:
    """The cluster's workers now: address -> threads."""
    return dict(client.nthreads())


def run_campaign(specs: Sequence[RunSpec], engine: Engine = Engine(), *, on_result: OnResult | None = None
                 ) -> CampaignRun:
    """Fly every RunSpec of ``specs`` on ``engine``; one RunResult per spec, in run order.

    ``on_result`` is called in the calling thread as each run's result arrives (a progress bar).
    Raises CampaignError when the cluster cannot be reached or has had no worker for ``engine.worker_wait_s``.
    """
    started = time.monotonic()
    token = uuid.uuid4().hex[:12]
    with ExitStack() as stack:
        client, described = _open_client(engine, stack)
        client.register_plugin(SolverWarmUp(), name=PLUGIN_NAME)
        seen = _workers(client)
        cores = sum(seen.values())
        if engine.scheduler is not None:
            described += f": {len(seen)} worker{'s' if len(seen) != 1 else ''}, {cores} thread{'s' if cores != 1 else ''}"
        startup = time.monotonic() - started
        flying_from = time.monotonic()
        futures = {client.submit(fly_run, spec, key=f"wayfinder-run-{spec.draw.run}-{token}", pure=False,
                                 retries=RETRIES): spec for spec in specs}
        results: dict[int, RunResult] = {}
        lost: set[str] = set()
        try:
            _collect(client, futures, results, lost, seen, engine, on_result)
        finally:
            pending = [f for f in futures if not f.done()]
            if pending:
                client.cancel(pending)
        flying = time.monotonic() - flying_from
    ordered = tuple(results[spec.draw.run] for spec in specs)
    return CampaignRun(results=ordered, engine=described, cores=cores, startup_s=startup, flying_s=flying,
                       workers_lost=len(lost))


def _collect(client: Client, futures: dict, results: dict[int, RunResult], lost: set[str], seen: dict[str, int],
             engine: Engine, on_result: OnResult | None) -> None:
    """Take each future's result once, as it finishes; watch the workers meanwhile."""
    finished = as_completed(list(futures))
    next_check = time.monotonic() + WORKER_CHECK_S
    alone_since: float | None = None
    total = len(futures)
    while len(results) < total:
        batch = finished.next_batch(block=False) if finished.has_ready() else []
        for future in batch:
            spec = futures[future]
            if spec.draw.run in results:  # never twice, whatever the cluster did
                continue
            results[spec.draw.run] = _result_of(future, spec)
            future.release()
            if on_result is not None:
                on_result(results[spec.draw.run], len(results), total)
        now = time.monotonic()
        if now >= next_check:
            next_check = now + WORKER_CHECK_S
            current = _workers(client)
            lost.update(set(seen) - set(current))
            seen.update(current)
            for address in lost:
                seen.pop(address, None)
            if current:
                alone_since = None
            elif alone_since is None:
                alone_since = now
            elif now - alone_since > engine.worker_wait_s:
                raise CampaignError(f"the cluster has had no worker for {engine.worker_wait_s:g} s: "
                                    f"{len(results)} of {total} runs done")
        if not batch:
            time.sleep(POLL_S)


def _result_of(future, spec: RunSpec) -> RunResult:
    """The run's result; a run Dask could not complete (a worker it killed, a task that raised) as failed."""
    try:
        result = future.result()
    except KilledWorker as exc:
        return RunResult.failed(spec, f"lost with the workers that ran it (Dask KilledWorker: {one_line(exc)})")
    except Exception as exc:  # noqa: BLE001 - a run that Dask could not run is that run's failure
        return RunResult.failed(spec, f"the task failed: {one_line(exc)}")
    if not isinstance(result, RunResult) or result.draw != spec.draw:
        return RunResult.failed(spec, f"the task returned {type(result).__name__} for another run")
    return result
