"""A small pool of spawned worker processes, started once and reused: by the sweeps of a study (the
cases of both designs, then the figures), so each worker pays its start-up (imports, the model, the
compiled kernels' cache loads: ~2 s a process) once per run.

Each worker gets one job at a time over its own pipe: ``(function, item)``, a picklable module-level
function and its argument. Unlike :class:`concurrent.futures.ProcessPoolExecutor` (whose pool breaks
as a whole when one process dies), a worker that dies here costs only the job it held: that job is
reported with the ``on_error`` message and a fresh worker takes its place.
"""

from __future__ import annotations

import multiprocessing as mp
import multiprocessing.connection as mpc
import os
from collections import deque

from ..errors import HeadneckError

__all__ = ["WorkerPool"]

#: Set in each pool worker unless already set, as Dask does for its workers: one BLAS/OpenMP thread
#: per process, so N workers use N cores instead of oversubscribing them.
_WORKER_ENV = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


def _pool_worker(conn, worker_function=None):
    """A worker's loop: ``(function, item)`` in, ``("ok", result)`` or ``("error", message)`` out
    (``worker_function``: the function of jobs sent as a bare item, for the older protocol). The stop
    message (None) ends the process at once (:func:`_exit_now`)."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle
    while True:
        try:
            job = conn.recv()
        except (EOFError, OSError):  # the parent is gone
            return _exit_now()
        if job is None:
            return _exit_now()
        function, item = job if worker_function is None else (worker_function, job)
        try:
            reply = ("ok", function(item))
        except BaseException as exc:  # a job that raises: the parent decides what it means
            reply = ("error", f"{type(exc).__name__}: {exc}")
        conn.send(reply)


def _exit_now():
    """End a worker's process at once, its standard streams flushed: a worker holds no open file
    (each job closes what it opens) and nothing of its interpreter's teardown is needed, which with
    numba, LLVM, Pinocchio and h5py loaded costs ~0.3-0.5 s a worker (measured on the study's pool),
    time the parent would wait in :meth:`WorkerPool.close`. ``atexit`` handlers of the worker do not run
    (e.g. a coverage tool's subprocess data is not written)."""
    import sys

    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (AttributeError, OSError, ValueError):
            pass
    os._exit(0)


class _Worker:
    def __init__(self, ctx):
        self.conn, child = ctx.Pipe(duplex=True)
        self.proc = ctx.Process(target=_pool_worker, args=(child,), daemon=True)
        added = {k: v for k, v in _WORKER_ENV.items() if k not in os.environ}
        os.environ.update(added)  # inherited by the spawned child
        try:
            self.proc.start()
        finally:
            for k in added:
                os.environ.pop(k, None)
        child.close()
        self.task = None

    def stop(self, timeout=5.0):
        try:
            self.conn.send(None)
        except (OSError, ValueError):
            pass
        self.proc.join(timeout=timeout)
        if self.proc.is_alive():
            self.proc.terminate()
            self.proc.join(timeout=timeout)
        self.conn.close()


def _dead_worker_message(proc):
    return f"worker process {proc.pid} died (exit code {proc.exitcode}) while running this case"


class WorkerPool:
    """Up to ``n_workers`` spawned processes, started on first use and kept until :meth:`close`
    (a context manager)."""

    def __init__(self, n_workers):
        self.n_workers = max(1, int(n_workers))
        self._ctx = mp.get_context("spawn")
        self._workers = []
        self.reruns = 0  # jobs of map() that failed on a worker and were run again in this process

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    @property
    def size(self):
        """The number of workers started (and not stopped)."""
        return len(self._workers)

    def close(self):
        """Stop every worker."""
        workers, self._workers = self._workers, []
        for w in workers:
            try:
                w.conn.send(None)
            except (OSError, ValueError):
                pass
        for w in workers:
            w.stop()

    def _alive(self, w, dead=False):
        """``w``, or a fresh worker in its place when its process is gone (``dead``: known to be,
        e.g. killed while idle between two runs)."""
        if not dead and w.proc.is_alive():
            return w
        w.conn.close()
        w.proc.join(timeout=10.0)
        return _Worker(self._ctx)

    def run(self, items, function, on_error, on_death=None, meanwhile=None):
        """Yield ``(item, result)`` as jobs finish, each item run as ``function(item)`` in a worker.

        A job that raises, or whose worker dies, yields ``on_error(item, message)`` as its result
        (``on_death(item, message)`` for a dead worker, when given). ``meanwhile``: a callable run once
        in this process as soon as the first jobs are on their workers (this process's own share of
        the work, done while they compute; an exception from it stops the workers still busy), or
        right away when there are no items.
        Items are handed out in the order given; a worker found dead before it gets one (killed while
        idle) is replaced first. Leaving the loop early stops the workers still busy (their results
        would come back to the next run).
        """
        pending = deque(items)
        while len(self._workers) < min(self.n_workers, len(pending)):
            self._workers.append(_Worker(self._ctx))
        workers = self._workers
        if not pending and meanwhile is not None:  # no jobs: this process's share still runs, once
            meanwhile, job = None, meanwhile
            job()
        try:
            while pending or any(w.task is not None for w in workers):
                for i, w in enumerate(workers):
                    if w.task is None and pending:
                        workers[i] = w = self._alive(w)
                        w.task = pending.popleft()
                        try:
                            w.conn.send((function, w.task))
                        except OSError:  # it died since: the item goes back, a fresh worker takes it
                            pending.appendleft(w.task)
                            w.task = None
                            workers[i] = self._alive(w, dead=True)
                if meanwhile is not None:
                    meanwhile, job = None, meanwhile
                    job()
                busy = [w for w in workers if w.task is not None]
                ready = mpc.wait([w.conn for w in busy] + [w.proc.sentinel for w in busy], timeout=1.0)
                if not ready:
                    continue
                for w in list(workers):
                    if w.task is None or (w.conn not in ready and w.proc.sentinel not in ready):
                        continue
                    reply = None
                    try:
                        if w.conn.poll():
                            reply = w.conn.recv()
                    except (EOFError, OSError):  # the worker is gone; reap it below
                        w.proc.join(timeout=10.0)
                    if reply is not None:
                        item, w.task = w.task, None
                        yield item, (reply[1] if reply[0] == "ok" else on_error(item, reply[1]))
                        continue
                    if w.proc.is_alive():
                        continue
                    item, w.task = w.task, None
                    yield item, (on_death or on_error)(item, _dead_worker_message(w.proc))
                    w.conn.close()
                    workers.remove(w)
                    if pending:
                        workers.append(_Worker(self._ctx))
        finally:
            for w in [w for w in workers if w.task is not None]:  # left early: stop what still runs
                workers.remove(w)
                w.proc.terminate()
                w.stop()

    def map(self, function, items, meanwhile=None):
        """``[function(item) for item in items]`` on the workers (in the items' order); a job that
        raises is run again in this process, so its exception is the original one. A job whose worker
        died (killed, out of memory, a crash in compiled code) is not run here again, where it could
        take this process down too: :class:`~headneck.errors.HeadneckError` names it, after every
        other job has finished. ``meanwhile``: as for :meth:`run`."""
        failed = object()
        done, died = {}, {}

        def on_death(item, message):
            died[item[0]] = message
            return failed

        for i, result in self.run(list(enumerate(items)), _Indexed(function), lambda item, msg: failed,
                                  on_death=on_death, meanwhile=meanwhile):
            done[i[0]] = result
        if died:
            i = min(died)
            name = getattr(function, "__qualname__", repr(function))
            raise HeadneckError(f"{name}({items[i]!r}): {died[i]}"
                                + (f" (and {len(died) - 1} more job(s))" if len(died) > 1 else ""))
        out = []
        for i, item in enumerate(items):
            if done.get(i, failed) is failed:
                self.reruns += 1
                out.append(function(item))
            else:
                out.append(done[i])
        return out


class _Indexed:
    """``function`` applied to the second element of an ``(index, item)`` pair (picklable)."""

    def __init__(self, function):
        self.function = function

    def __call__(self, pair):
        return self.function(pair[1])


def process_pool(tasks, function, n_workers, on_error):
    """The jobs ``function(task)`` on a pool of ``n_workers`` processes started for them and stopped
    after them (yields ``(task, result)``; see :meth:`WorkerPool.run`)."""
    with WorkerPool(n_workers) as pool:
        yield from pool.run(tasks, function, on_error)
