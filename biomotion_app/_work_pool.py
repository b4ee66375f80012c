"""Heavy work out of the server process: a bounded pool of worker processes, fair between
sessions.

Streamlit runs every session's script in a thread of one process, so a validation (seconds to
minutes of CPU, much of it holding the GIL) slows every other student's slider, and twenty
of them queue behind one another on one core.  Here such work runs in worker processes
(:class:`concurrent.futures.ProcessPoolExecutor`, started with ``spawn``: no fork of a
threaded server), at most ``workers`` jobs at a time:

- **shared by key**: a job asked for while the same key is waiting or running joins it,
  and one asked for again soon after it finished gets its result (the session that
  asked may have left the page while it ran: :data:`KEEP_S`);
- **fair**: waiting jobs start round robin between sessions, so a session that asked for
  several runs does not make another wait for all of them;
- **bounded**: at most ``max_waiting`` jobs wait in all and ``max_per_session`` per session;
  beyond, :class:`ServerBusy` (the page says so and asks to try again);
- **visible**: the caller sees its job's queue position while it waits, then the job's
  progress, relayed from the worker.

Jobs and their results cross the process boundary by pickle between this server and the
workers it started (in memory, never from a file or the network).
"""

from __future__ import annotations

import concurrent.futures
import itertools
import multiprocessing
import os
import threading
import time
from collections import OrderedDict, deque
from collections.abc import Callable, Hashable
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from typing import Any

from biomotion.core import LIMITS

#: Worker processes when ``$BIOMOTION_WORKERS`` does not say (0 there: run in the caller's
#: thread, no pool): one per core, at most 4.
DEFAULT_WORKERS = min(4, os.cpu_count() or 1)
#: How often (s) a waiting caller looks at its job and a worker reports progress.
TICK_S = 0.2
#: Finished jobs kept for a caller that comes back (s, and at most this many).
KEEP_S, KEEP_JOBS = 300.0, 8


class ServerBusy(RuntimeError):
    """More jobs are waiting than the pool accepts: the caller should try again later."""


@dataclass(eq=False)
class Job:
    """One unit of work: ``fn(*args, progress=...)`` in a worker, under ``key``."""

    key: Hashable
    session: str
    fn: Callable
    args: tuple
    id: int = 0
    state: str = "waiting"  # waiting, running, done
    done: int = 0
    total: int = 0
    result: concurrent.futures.Future = field(default_factory=concurrent.futures.Future)


# Worker side: the queue progress is reported on, set by the pool's initializer.
_EVENTS = None


def _init_worker(events) -> None:
    global _EVENTS
    _EVENTS = events
    import biomotion  # noqa: F401  (the first job should not pay for the import)


def _run(job_id: int, fn: Callable, args: tuple):
    last = [0.0]

    def progress(done: int, total: int) -> None:
        now = time.monotonic()
        if now - last[0] >= TICK_S or done >= total:
            last[0] = now
            _EVENTS.put((job_id, int(done), int(total)))

    return fn(*args, progress=progress)


def _nothing(progress=None) -> None:
    """A job that starts a worker process."""


class WorkPool:
    """A bounded pool of worker processes running :class:`Job` s round robin by session.

    Parameters
    ----------
    workers : int
        Worker processes (jobs running at once).
    max_waiting : int
        Jobs waiting in all (not yet running) beyond which :meth:`submit` raises
        :class:`ServerBusy` (default ``bm.LIMITS["jobs_waiting"]``).
    max_per_session : int
        Jobs one session may have waiting or running (``bm.LIMITS["jobs_per_session"]``).
    keep : int
        Finished jobs kept for :data:`KEEP_S` for a caller that asks again (0: none).
    """

    def __init__(self, workers: int = DEFAULT_WORKERS,
                 max_waiting: int = int(LIMITS["jobs_waiting"][1]),
                 max_per_session: int = int(LIMITS["jobs_per_session"][1]),
                 keep: int = KEEP_JOBS):
        if workers < 1:
            raise ValueError(f"workers={workers}; expected at least 1")
        self.workers, self.max_waiting, self.max_per_session = workers, max_waiting, \
            max_per_session
        self.keep = keep
        # Reentrant: a job that is done already runs its callback inside _dispatch.
        self._lock = threading.RLock()
        self._jobs: dict[Hashable, Job] = {}          # waiting or running, by key
        self._by_id: dict[int, Job] = {}
        self._waiting: OrderedDict[str, deque[Job]] = OrderedDict()  # session -> its queue
        self._finished_jobs: OrderedDict[Hashable, tuple[float, Job]] = OrderedDict()
        self._running = 0
        self._closed = False
        self._ids = itertools.count(1)
        self._context = multiprocessing.get_context("spawn")
        self._events = self._context.SimpleQueue()
        self._executor = self._new_executor()
        threading.Thread(target=self._listen, name="work-pool-progress", daemon=True).start()
        for _ in range(workers):  # start the workers now, not at a student's first click
            self._executor.submit(_nothing)

    def _new_executor(self) -> concurrent.futures.ProcessPoolExecutor:
        return concurrent.futures.ProcessPoolExecutor(
            self.workers, mp_context=self._context, initializer=_init_worker,
            initargs=(self._events,))

    def _listen(self) -> None:
        while True:
            job_id, done, total = self._events.get()
            with self._lock:
                job = self._by_id.get(job_id)
                if job is not None:
                    job.done, job.total = done, total

    def submit(self, key: Hashable, session: str, fn: Callable, *args) -> Job:
        """The job of ``key``: the one waiting or running, else ``fn(*args)`` queued for
        ``session``.  ``fn`` must be importable by the workers and take ``progress=``."""
        with self._lock:
            job = self._jobs.get(key) or self._kept(key)
            if job is not None:
                return job
            waiting = sum(len(q) for q in self._waiting.values())
            if waiting >= self.max_waiting:
                raise ServerBusy(f"the server is busy: {waiting} computations are waiting "
                                 f"(at most {self.max_waiting}); please try again in a minute")
            mine = sum(j.session == session for j in self._jobs.values())
            if mine >= self.max_per_session:
                raise ServerBusy(f"you already have {mine} computations waiting or running (at "
                                 f"most {self.max_per_session}); please wait for them")
            job = Job(key, session, fn, args, id=next(self._ids))
            self._jobs[key] = self._by_id[job.id] = job
            self._waiting.setdefault(session, deque()).append(job)
            self._dispatch()
        return job

    def _kept(self, key: Hashable) -> Job | None:
        """The finished job of ``key`` if it finished within :data:`KEEP_S` and succeeded."""
        now = time.monotonic()
        while self._finished_jobs and now - next(iter(self._finished_jobs.values()))[0] > KEEP_S:
            self._finished_jobs.popitem(last=False)
        kept = self._finished_jobs.get(key)
        return kept[1] if kept is not None else None

    def _order(self) -> list[Job]:
        """Waiting jobs in the order they will start: round robin over sessions, from the
        session whose turn is next."""
        queues = [list(q) for q in self._waiting.values()]
        return [j for row in itertools.zip_longest(*queues) for j in row if j is not None]

    def _dispatch(self) -> None:
        """Start waiting jobs while a worker is free (call with the lock held)."""
        while self._running < self.workers and self._waiting and not self._closed:
            session, queue = next(iter(self._waiting.items()))
            job = queue.popleft()
            del self._waiting[session]
            if queue:  # the session's next job goes to the back of the round
                self._waiting[session] = queue
            job.state = "running"
            self._running += 1
            try:
                future = self._executor.submit(_run, job.id, job.fn, job.args)
            except BrokenProcessPool:  # a worker died since the last job: start afresh
                self._executor = self._new_executor()
                future = self._executor.submit(_run, job.id, job.fn, job.args)
            executor = self._executor
            future.add_done_callback(lambda f, job=job, executor=executor:
                                     self._finished(job, f, executor))

    def _finished(self, job: Job, future: concurrent.futures.Future, executor) -> None:
        with self._lock:
            self._running -= 1
            job.state = "done"
            job.args = ()  # a kept job holds its result, not its inputs (a cohort, a model)
            self._jobs.pop(job.key, None)
            self._by_id.pop(job.id, None)
            error = future.exception()
            if isinstance(error, BrokenProcessPool):
                if executor is self._executor:  # the first of its jobs to hear of it
                    self._executor = self._new_executor()
                error = RuntimeError("a worker process stopped during this computation (the "
                                     "server may be short of memory); please try again")
            if error is None:
                job.result.set_result(future.result())
                self._finished_jobs[job.key] = (time.monotonic(), job)
                self._finished_jobs.move_to_end(job.key)
                while len(self._finished_jobs) > self.keep:
                    self._finished_jobs.popitem(last=False)
            else:
                job.result.set_exception(error)
            self._dispatch()

    def position(self, job: Job) -> int:
        """1 for the next job to start, 2 for the one after...; 0 once it runs."""
        with self._lock:
            if job.state != "waiting":
                return 0
            return self._order().index(job) + 1

    def wait(self, job: Job, update: Callable[[Job, int], None] | None = None) -> Any:
        """The job's result (its exception raised here), calling ``update(job, position)``
        whenever its position or progress changes while it waits or runs."""
        seen = None
        while True:
            try:
                return job.result.result(timeout=TICK_S)
            except concurrent.futures.TimeoutError:
                now = (self.position(job), job.done, job.total)
                if update is not None and now != seen:
                    seen = now
                    update(job, now[0])

    def run(self, key: Hashable, session: str, fn: Callable, *args,
            update: Callable[[Job, int], None] | None = None) -> Any:
        """:meth:`submit` then :meth:`wait`."""
        return self.wait(self.submit(key, session, fn, *args), update)

    def shutdown(self) -> None:
        """Stop the workers; jobs still waiting fail with a RuntimeError."""
        with self._lock:
            self._closed = True
            for queue in self._waiting.values():
                for job in queue:
                    job.result.set_exception(RuntimeError("the server is shutting down"))
            self._waiting.clear()
        self._executor.shutdown(wait=False, cancel_futures=True)


def workers_from_environment(value: str | None = None) -> int:
    """Worker processes asked for by ``$BIOMOTION_WORKERS`` (default
    :data:`DEFAULT_WORKERS`; 0: no pool)."""
    value = os.environ.get("BIOMOTION_WORKERS") if value is None else value
    if value is None or value.strip() == "":
        return DEFAULT_WORKERS
    try:
        n = int(value)
    except ValueError:
        raise ValueError(f"BIOMOTION_WORKERS={value!r}; expected a whole number of worker "
                         "processes from 0 (none: work runs in the page's thread) to 64") \
            from None
    if not 0 <= n <= 64:
        raise ValueError(f"BIOMOTION_WORKERS={n}; expected 0 (no pool) to 64 worker processes")
    return n
