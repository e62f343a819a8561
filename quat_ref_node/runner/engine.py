"""Run campaign runs on Dask (a LocalCluster by default, or a scheduler) or a process pool."""

import asyncio
from concurrent.futures import as_completed as pool_completed, ProcessPoolExecutor
import contextlib
from dataclasses import dataclass
import hashlib
import logging
import multiprocessing
import os
import signal
import socket
import struct
from typing import Any, Callable, Dict, Iterator, List, Optional, Sequence, Tuple
import urllib.parse

from . import CONNECT_TIMEOUT, SMALL_CAMPAIGN_TICKS
from ..core.campaign.computation import compute_run

from ..core.campaign.runs import first_fields, METRICS, RunResult, RunSpec
from ..core.errors import QuatRefError, quoted
from ..parameters import resolve

#: Engine names: auto is Dask when it is installed and the campaign is not small, else the
#: process pool.
ENGINES = ('auto', 'dask', 'processes')
#: Largest handshake read from a scheduler before Dask connects: a real one is about 200 bytes.
MAX_HANDSHAKE_BYTES = 1 << 16


class EngineError(QuatRefError):
    """A Dask scheduler that is no ``tcp://HOST:PORT``, cannot be reached or is no scheduler."""


#: A pool worker's environment, as a Dask nanny's: numpy's linear algebra on one thread, so
#: that its sums (numpy.dot of 1e4 values and more) add in the same order on every engine.
SINGLE_THREADED = {'OMP_NUM_THREADS': '1', 'OPENBLAS_NUM_THREADS': '1', 'MKL_NUM_THREADS': '1'}


@dataclass(frozen=True)
class EngineOptions:
    """
    Where and how the runs are computed.

    :param engine: one of :data:`ENGINES`.
    :param scheduler: ``tcp://HOST:PORT`` of a running Dask scheduler, or None for a local
        cluster.
    :param workers: local worker processes (default: one per CPU this process may use).
    :param runs_per_task: runs computed by one task (fewer, longer tasks for short runs).
    :param connect_timeout: seconds to reach the scheduler and to hear its handshake.
    """

    engine: str = 'auto'
    scheduler: Optional[str] = None
    workers: Optional[int] = None
    runs_per_task: int = 1
    connect_timeout: float = CONNECT_TIMEOUT


def scheduler_endpoint(address: str) -> Tuple[str, int]:
    """
    Return the host and port of a ``tcp://HOST:PORT`` address.

    :param address: the scheduler's address, as ``--scheduler`` takes it.
    :raises EngineError: naming the address and the form expected.
    """
    expected = (f'--scheduler {quoted(address)} is invalid; expected tcp://HOST:PORT, PORT in '
                '[1, 65535]')
    try:
        parts = urllib.parse.urlsplit(address)
        port = parts.port
    except ValueError:
        raise EngineError(expected) from None
    if (parts.scheme != 'tcp' or not parts.hostname or port is None or port == 0
            or parts.path or parts.query or parts.fragment or parts.username):
        raise EngineError(expected)
    return parts.hostname, port


def check_scheduler(address: str, timeout: float) -> None:
    """
    Connect to a scheduler and read its handshake within ``timeout``, before Dask does.

    A Dask server speaks first: an 8-byte length, then that many bytes. Dask would allocate
    whatever length a peer sends; here a length above :data:`MAX_HANDSHAKE_BYTES` means the
    peer is no scheduler, and nothing is allocated from it.

    :param address: ``tcp://HOST:PORT``.
    :param timeout: seconds for the connection and for the handshake each.
    :raises EngineError: for an invalid address, a refused or timed out connection, or a peer
        that does not answer as a Dask scheduler.
    """
    host, port = scheduler_endpoint(address)
    try:
        with socket.create_connection((host, port), timeout=timeout) as connection:
            header = _receive(connection, 8, address)
            (length,) = struct.unpack('<Q', header)
            if not 0 < length <= MAX_HANDSHAKE_BYTES:
                raise EngineError(f'the peer at --scheduler {address} is no Dask scheduler: it '
                                  f'announced {length} bytes, a handshake has at most '
                                  f'{MAX_HANDSHAKE_BYTES}')
            _receive(connection, length, address)
    except socket.timeout:
        raise EngineError(f'--scheduler {address}: no Dask scheduler answered within '
                          f'{timeout:g} s (--connect-timeout)') from None
    except OSError as error:
        raise EngineError(f'--scheduler {address}: cannot connect '
                          f'({error.strerror or error})') from None
    except UnicodeError:  # a host name the resolver cannot encode (a label over 63 letters)
        raise EngineError(f'--scheduler {address}: cannot connect (not a host name)') from None


def _receive(connection: socket.socket, count: int, address: str) -> bytes:
    """Return exactly ``count`` bytes, or raise EngineError when the peer closes first."""
    data = bytearray()
    while len(data) < count:
        chunk = connection.recv(count - len(data))
        if not chunk:
            raise EngineError(f'the peer at --scheduler {address} is no Dask scheduler: it '
                              'closed the connection before a handshake')
        data.extend(chunk)
    return bytes(data)


def local_workers() -> int:
    """Return the number of CPUs this process may run on."""
    return len(os.sched_getaffinity(0)) if hasattr(os, 'sched_getaffinity') else (
        os.cpu_count() or 1)


def run_batch(specs: Sequence[RunSpec]) -> List[Dict[str, Any]]:
    """
    Compute runs on a worker; return their results as plain values (what travels back).

    An estimator's ``SystemExit`` or ``KeyboardInterrupt`` fails its run: a worker ignores the
    stop signals, so neither is the user's, and neither may end the worker or the command.

    :param specs: the runs.
    """
    results = []
    for spec in specs:
        try:
            result = compute_run(spec, resolve)
        except (KeyboardInterrupt, SystemExit) as error:
            result = _failed(spec, _describe(error))
        results.append(result.as_dict())
    return results


def batches(specs: Sequence[RunSpec], size: int) -> List[List[RunSpec]]:
    """
    Return the runs cut into tasks of ``size`` runs, in order.

    :param specs: the runs.
    :param size: runs per task, >= 1.
    """
    return [list(specs[start:start + size]) for start in range(0, len(specs), size)]


def _task_key(batch: Sequence[RunSpec]) -> str:
    digest = hashlib.sha256(''.join(spec.key() for spec in batch).encode()).hexdigest()
    return f'quat_ref-runs-{digest[:24]}'


def _failed(spec: RunSpec, message: str) -> RunResult:
    """Return a ``failed`` result for a run that ended without its own result."""
    row = {**first_fields(spec), 'status': 'failed', 'message': message, 'compute_s': 0.0,
           'ticks_per_s': 0.0, **dict.fromkeys(METRICS, float('nan'))}
    return RunResult(key=row['key'], row=row)


def _describe(error: BaseException) -> str:
    return f'{type(error).__name__}: {error}' if str(error) else type(error).__name__


def _lost(batch: Sequence[RunSpec], error: BaseException) -> List[RunResult]:
    """Return ``failed`` results for the runs of a task the engine itself lost."""
    return [_failed(spec, _describe(error)) for spec in batch]


def dask_available() -> bool:
    """Return True when dask.distributed can be imported."""
    try:
        import distributed  # noqa: F401
    except ImportError:
        return False
    return True


def execute(specs: Sequence[RunSpec], options: EngineOptions,
            on_result: Callable[[RunResult], None], note: Callable[[str], None],
            meanwhile: Callable[[], None] = lambda: None, ticks: Optional[int] = None) -> None:
    """
    Compute every run and hand each result to ``on_result`` as it arrives.

    A run that fails comes back as a ``failed`` result; a worker that dies has its tasks
    computed again elsewhere (Dask). A stop signal cancels what is left and shuts the
    workers down before it propagates.

    :param specs: the runs to compute.
    :param options: the engine.
    :param on_result: called in this process with each result.
    :param note: called with messages for the user (the dashboard link, the engine chosen).
    :param meanwhile: called once the workers are starting, before the first result is
        awaited: what the command will need afterwards loads while they start.
    :param ticks: the ticks of the runs together, if known: ``auto`` computes at most
        :data:`SMALL_CAMPAIGN_TICKS` on the process pool.
    """
    tasks = batches(specs, options.runs_per_task)
    if not tasks:
        return
    engine = options.engine
    if engine == 'auto':
        if options.scheduler:
            engine = 'dask'
        elif ticks is not None and ticks <= SMALL_CAMPAIGN_TICKS:
            # Decided before dask_available(): importing Dask alone takes 0.4 s.
            engine = 'processes'
            note(f'{ticks} ticks to compute: a local process pool starts faster than a Dask '
                 'cluster (the same results; --engine dask for one and its dashboard)')
        elif dask_available():
            engine = 'dask'
        else:
            engine = 'processes'
            note('dask.distributed is not installed: using a local process pool (the same '
                 "results; pip install 'quat_ref_node[campaigns]' for clusters and the "
                 'dashboard)')
    run = _execute_dask if engine == 'dask' else _execute_pool
    # Closed here, not when garbage collected: a stop signal raised in on_result shuts the
    # workers down while the command's signal handlers still guard the clean-up.
    reported = set()
    with contextlib.closing(run(tasks, options, note, meanwhile)) as arrivals:
        for results in arrivals:
            for result in results:
                reported.add(result.key)
                on_result(result)
    # Whatever ended a task without its results (a worker's exit, a lost future), its runs
    # fail: the command never counts a run it did not see as done. Looked for only when runs
    # are missing: a key costs a hash of the run's parameters, already paid in the plan.
    if len(reported) < len(specs):
        for spec in specs:
            if spec.key() not in reported:
                reported.add(spec.key())
                on_result(_failed(spec, 'the engine returned no result for this run'))


def _ignore_interrupts() -> None:
    # Ctrl-C reaches the whole process group: the parent alone decides what to stop.
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def dask_setup(worker: Any) -> None:
    """
    Make a local cluster's worker process ignore Ctrl-C, as the pool's workers do.

    Dask calls this in each worker process it starts (or restarts), this module being the
    workers' preload. Without it a worker's event loop turns the terminal's SIGINT into a
    KeyboardInterrupt traceback on stderr while the parent is still closing the cluster.

    :param worker: the Dask worker (unused).
    """
    _ignore_interrupts()


def _execute_pool(tasks: List[List[RunSpec]], options: EngineOptions,
                  note: Callable[[str], None], meanwhile: Callable[[], None]
                  ) -> Iterator[Any]:
    workers = min(options.workers or local_workers(), len(tasks))
    note(f'computing on a local process pool of {workers} workers')
    # spawn: a fresh interpreter per worker, as Dask's workers are (no inherited threads).
    executor = ProcessPoolExecutor(max_workers=workers,
                                   mp_context=multiprocessing.get_context('spawn'),
                                   initializer=_ignore_interrupts)
    finished = False
    try:
        with _environment(SINGLE_THREADED):  # the workers start at the first submissions
            futures = {executor.submit(run_batch, batch): batch for batch in tasks}
        meanwhile()
        for future in pool_completed(futures):
            batch = futures[future]
            try:
                results = [RunResult.from_dict(data) for data in future.result()]
            except Exception as error:  # a worker process that died: its runs are lost
                results = _lost(batch, error)
            yield results
        finished = True
    finally:
        if not finished:
            # A stop signal: the runs in progress are computed next time, and a stuck
            # estimator would never return, so the workers end now instead of after them.
            _kill_workers(executor)
        executor.shutdown(wait=True, cancel_futures=True)


@contextlib.contextmanager
def _environment(values: Dict[str, str]) -> Iterator[None]:
    """Set environment variables for the processes started in the block; restore them."""
    previous = {name: os.environ.get(name) for name in values}
    os.environ.update(values)
    try:
        yield
    finally:
        for name, value in previous.items():
            if value is None:
                del os.environ[name]
            else:
                os.environ[name] = value


def _kill_workers(executor: ProcessPoolExecutor) -> None:
    # The pool names no public way to end its processes before Python 3.14's
    # terminate_workers(); its process table is the one record of them.
    for process in list(executor._processes.values()):
        process.kill()


def _execute_dask(tasks: List[List[RunSpec]], options: EngineOptions,
                  note: Callable[[str], None], meanwhile: Callable[[], None]
                  ) -> Iterator[Any]:
    from dask.distributed import as_completed, Client, LocalCluster

    cluster = None
    if options.scheduler:
        check_scheduler(options.scheduler, options.connect_timeout)
        try:
            client = Client(options.scheduler, timeout=options.connect_timeout)
        except (OSError, asyncio.TimeoutError) as error:
            raise EngineError(f'--scheduler {options.scheduler}: the Dask client could not '
                              f'connect within {options.connect_timeout:g} s ({error})') from None
        note(f'computing on the Dask cluster at {options.scheduler}')
    else:
        # No worker without a task: each one started costs an interpreter and its imports.
        workers = min(options.workers or local_workers(), len(tasks))
        # Dask logs a lost connection at ERROR with a traceback, as a worker's heartbeat that
        # meets the scheduler closed first after a Ctrl-C: the command says itself, in one line
        # each, which runs did not come back.
        cluster = LocalCluster(n_workers=0, threads_per_worker=1, processes=True,
                               dashboard_address=':0' if _has_dashboard() else None,
                               silence_logs=logging.CRITICAL, preload=[__name__])
        cluster.scale(workers)  # asks for them and returns: they start while tasks queue
        client = Client(cluster)
        note(f'computing on a local Dask cluster of {workers} workers')
    if _has_dashboard() and client.dashboard_link:
        note(f'Dask dashboard: {client.dashboard_link}')
    futures = []
    try:
        futures = [client.submit(run_batch, batch, key=_task_key(batch), pure=False)
                   for batch in tasks]
        meanwhile()
        batch_of = {future.key: batch for future, batch in zip(futures, tasks)}
        for future in as_completed(futures):
            batch = batch_of[future.key]
            try:
                results = [RunResult.from_dict(data) for data in future.result()]
            except Exception as error:  # KilledWorker after too many deaths, a lost scheduler
                results = _lost(batch, error)
            yield results
            future.release()
    finally:
        if futures:
            client.cancel(futures)
        client.close()
        if cluster is not None:
            cluster.close()


def _has_dashboard() -> bool:
    try:
        import bokeh  # noqa: F401
    except ImportError:
        return False
    return True
