"""Running chunks of work in this process, on an embedded Dask ``LocalCluster`` or on an existing cluster.

A chunk is a pure function of its argument (chunk index, chunk seed, scenario, settings) that returns
arrays, so where it runs changes nothing in what it returns. :class:`ChunkRunner` maps such a function
over chunk arguments and yields each result as it completes:

* ``workers=1`` and no scheduler: in this process, in order (no Dask at all);
* ``workers=N > 1``: a ``LocalCluster`` of N worker processes with one thread each, bound to 127.0.0.1,
  without a dashboard, started and closed by the runner;
* ``scheduler="tcp://HOST:PORT"``: an existing cluster (``dask scheduler`` and ``dask worker``).

Dask is the scheduler, queue and worker protocol: a task that raises is retried once
(``retries=1``), a worker lost mid-chunk is rescheduled by the scheduler; a chunk that still fails is
yielded as a :class:`ChunkFailure`, never dropped. On a worker each chunk runs with one numba thread,
so N workers use N cores, as the single process does with its numba threads.
"""

from __future__ import annotations

import contextlib
import logging
import os
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

from smc_mujoco.errors import UsageError
from smc_mujoco.interrupts import deferred_signals, ignore_ctrl_c

#: Seconds allowed for connecting to a ``--scheduler`` before it is reported unreachable.
CONNECT_TIMEOUT = 5.0
#: Times a chunk that raised is run again before it counts as failed.
RETRIES = 1
#: Test hook: comma-separated chunk indices whose chunk function raises (on every try), to show how a
#: failing chunk is reported. Read where the chunk runs, so it reaches LocalCluster workers (which
#: inherit the environment) as well as this process.
FAIL_CHUNKS_ENV = "SMC_MUJOCO_FAIL_CHUNKS"
#: Test hook: a file path; the first chunk that starts on a Dask worker while the file does not exist
#: creates it and ends its worker process at once (a worker lost mid-chunk, exactly once).
LOSE_WORKER_ENV = "SMC_MUJOCO_LOSE_WORKER"


@dataclass(frozen=True)
class ChunkFailure:
    """A chunk that failed on every try.

    Attributes:
        index: the chunk's index.
        error: the last exception's type and message.
    """

    index: int
    error: str


def require_workers(workers: object) -> int:
    """``workers`` as an int >= 1, or UsageError."""
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise UsageError(f"--workers {workers!r} must be an integer >= 1 (worker processes)")
    return workers


def injected_failure(index: int) -> None:
    """Raise if chunk ``index`` is named in :data:`FAIL_CHUNKS_ENV` (the documented test hook)."""
    names = os.environ.get(FAIL_CHUNKS_ENV, "")
    if names and str(index) in {p.strip() for p in names.split(",")}:
        raise RuntimeError(f"failure injected into chunk {index} by {FAIL_CHUNKS_ENV}")


def dask_setup(worker: Any) -> None:
    """Dask's preload hook, run in each worker process of the embedded ``LocalCluster`` as it starts.

    The worker ignores SIGINT (:func:`smc_mujoco.interrupts.ignore_ctrl_c`): a Ctrl-C at the terminal reaches
    it too, and would print its own KeyboardInterrupt traceback beside the run's one line.

    Args:
        worker: the Dask worker (unused).
    """
    ignore_ctrl_c()


def _on_worker(fn: Callable[[Any], Any], arg: Any) -> Any:
    """Run ``fn(arg)`` on a Dask worker thread with one numba thread (one core per single-threaded worker)."""
    import numba

    marker = os.environ.get(LOSE_WORKER_ENV)
    if marker:
        try:
            with open(marker, "x", encoding="utf-8") as f:
                f.write(f"worker process {os.getpid()} ended\n")
        except FileExistsError:
            pass
        else:
            os._exit(1)  # the documented test hook: this worker dies mid-chunk
    numba.set_num_threads(1)
    return fn(arg)


class ChunkRunner:
    """Where chunks run; a context manager that closes the cluster or client it opened.

    Args:
        workers: worker processes (1: this process, no Dask).
        scheduler: address of an existing scheduler (``tcp://HOST:PORT``); overrides ``workers``.
    """

    def __init__(self, workers: int = 1, scheduler: str | None = None) -> None:
        self.workers = require_workers(workers)
        self.scheduler = scheduler
        self._stack = contextlib.ExitStack()
        self.client: Any = None
        self._loop_log: int | None = None  # tornado's error-log level before the client (see _quiet_loop)

    @property
    def where(self) -> str:
        """Where the chunks run, in words."""
        if self.scheduler:
            n = len(self.client.scheduler_info(n_workers=-1)["workers"]) if self.client is not None else "?"
            return f"cluster at {self.scheduler} ({n} workers)"
        if self.workers > 1:
            return f"LocalCluster of {self.workers} worker processes on 127.0.0.1"
        return "this process"

    @property
    def parallelism(self) -> int:
        """Chunks that can run at once: the cluster's worker threads (1 in this process)."""
        if self.client is None:
            return 1
        info = self.client.scheduler_info(n_workers=-1)["workers"]
        return max(1, sum(int(w.get("nthreads", 1)) for w in info.values()))

    def __enter__(self) -> ChunkRunner:
        try:
            if self.scheduler:
                self.client = self._connect(self.scheduler)
            elif self.workers > 1:
                from distributed import Client, LocalCluster

                # a Ctrl-C while the cluster starts acts once it is built, so that closing it ends its
                # worker processes and frees their semaphores
                with deferred_signals():
                    cluster = self._stack.enter_context(
                        LocalCluster(
                            n_workers=self.workers,
                            threads_per_worker=1,
                            processes=True,
                            host="127.0.0.1",
                            dashboard_address=None,
                            # no dashboard; the scheduler's HTTP routes (health, metrics) on a free port of
                            # 127.0.0.1, not 8787, so that two runs at once neither collide nor warn
                            scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},
                            silence_logs=logging.ERROR,
                            # each worker process runs dask_setup below as it starts: it ignores Ctrl-C,
                            # which the run acts on here by closing the cluster
                            preload=[__name__],
                        )
                    )
                    self._quiet_loop()
                    self.client = self._stack.enter_context(Client(cluster))
        except BaseException:
            self._stack.close()
            raise
        return self

    def _connect(self, address: str) -> Any:
        from distributed import Client

        if not isinstance(address, str) or "://" not in address:
            raise UsageError(f"--scheduler {address!r} is not an address; expected tcp://HOST:PORT")
        logging.getLogger("distributed").setLevel(logging.CRITICAL)
        try:
            client = Client(address, timeout=CONNECT_TIMEOUT)
        except (OSError, TimeoutError, ValueError) as exc:
            reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise UsageError(
                f"--scheduler {address!r} is not reachable within {CONNECT_TIMEOUT:g} s ({reason[:120]}); "
                "start it with `dask scheduler` and give its tcp:// address"
            ) from None
        finally:
            logging.getLogger("distributed").setLevel(logging.WARNING)
        self._quiet_loop()
        return self._stack.enter_context(client)

    def __exit__(self, exc_type: type[BaseException] | None, *exc: object) -> None:
        try:
            self._stack.close()
        finally:
            if self._loop_log is not None and not (exc_type is not None and issubclass(exc_type, KeyboardInterrupt)):
                logging.getLogger("tornado.application").setLevel(self._loop_log)

    def _quiet_loop(self) -> None:
        """Keep the event loop's error log off while a client is open.

        Interrupted while the client waits on the cluster, distributed's ``sync()`` hands a cancel to the
        event loop, which can fail as the loop closes and log its traceback from tornado's thread
        ("NameError: cannot access free variable 'future'", seen once in a loaded CI run) beside the tool's
        one line. Chunk failures come back through their futures and are reported by the run; after an
        interrupt the log stays off for the rest of the process, which is ending.
        """
        logger = logging.getLogger("tornado.application")
        self._loop_log = logger.level
        logger.setLevel(logging.CRITICAL + 1)

    def map(self, fn: Callable[[Any], Any], items: Sequence[tuple[int, Any]]) -> Iterator[tuple[int, Any]]:
        """Run ``fn(arg)`` for each ``(index, arg)``; yield ``(index, result)`` or ``(index, ChunkFailure)``.

        In this process the order is that of ``items``; on a cluster it is the order of completion.
        Results are released as soon as they are yielded, so memory holds the chunks in flight only.
        """
        if self.client is None:
            yield from self._map_here(fn, items)
            return
        from distributed import as_completed

        keys = {}
        futures = []
        for index, arg in items:
            key = f"chunk-{index}-{os.urandom(6).hex()}"
            fut = self.client.submit(_on_worker, fn, arg, retries=RETRIES, pure=False, key=key)
            keys[fut.key] = index
            futures.append(fut)
        try:
            for fut in as_completed(futures):
                index = keys[fut.key]
                if fut.status == "error":
                    exc = fut.exception()
                    yield index, ChunkFailure(index, f"{type(exc).__name__}: {exc}")
                else:
                    yield index, fut.result()
                fut.release()
        finally:
            for fut in futures:
                fut.cancel()

    @staticmethod
    def _map_here(fn: Callable[[Any], Any], items: Sequence[tuple[int, Any]]) -> Iterator[tuple[int, Any]]:
        for index, arg in items:
            for attempt in range(RETRIES + 1):
                try:
                    result = fn(arg)
                    break
                except Exception as exc:  # a chunk that raises is retried once, then reported
                    if attempt == RETRIES:
                        result = ChunkFailure(index, f"{type(exc).__name__}: {exc}")
            yield index, result
