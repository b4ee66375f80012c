"""Results of long computations that report progress, computed once per server.

``st.cache_data`` records every element a cached function draws, so that it
can replay them on a cache hit; a progress bar created *outside* the function
and updated from inside it cannot be replayed, and Streamlit raises
``CacheReplayClosureError`` on the next visit with the same settings (issue
13).  Here the computation runs outside any Streamlit cache, with the caller's
progress callback, and only its result is kept: the page draws its own
progress bar, and a revisit (or another session with the same settings) gets
the stored result without calling the callback at all.

The store lives in ``st.cache_resource`` (one per server, cleared with the
other caches).  Results are shared between sessions: callers must never
mutate them.  Two sessions that ask for the same key at once compute it once;
the second waits for the first.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from collections.abc import Callable, Hashable
from typing import Any

import streamlit as st

Progress = Callable[[int, int], None]


class ProgressCache:
    """A bounded, thread-safe store of results, filled by computations that report progress.

    Parameters
    ----------
    max_entries : int
        Least recently used results beyond this many are dropped.
    """

    def __init__(self, max_entries: int = 16):
        if max_entries < 1:
            raise ValueError(f"max_entries={max_entries}; expected at least 1")
        self.max_entries = max_entries
        self._values: OrderedDict[Hashable, Any] = OrderedDict()
        self._lock = threading.Lock()
        self._computing: dict[Hashable, threading.Lock] = {}

    def __contains__(self, key: Hashable) -> bool:
        with self._lock:
            return key in self._values

    def __len__(self) -> int:
        with self._lock:
            return len(self._values)

    def get_or_compute(self, key: Hashable, compute: Callable[[Progress | None], Any],
                       progress: Progress | None = None) -> Any:
        """The stored result for ``key``, or ``compute(progress)`` stored under it.

        ``progress(done, total)`` is called only by a computation that runs
        here, in the caller's thread, so it may draw Streamlit elements.  An
        exception in ``compute`` is raised to the caller and nothing is stored.
        """
        with self._lock:
            if key in self._values:
                self._values.move_to_end(key)
                return self._values[key]
            key_lock = self._computing.setdefault(key, threading.Lock())
        with key_lock:
            with self._lock:
                if key in self._values:  # another session computed it meanwhile
                    self._values.move_to_end(key)
                    return self._values[key]
            try:
                value = compute(progress)
                with self._lock:
                    self._values[key] = value
                    while len(self._values) > self.max_entries:
                        self._values.popitem(last=False)
            finally:
                with self._lock:
                    self._computing.pop(key, None)
            return value


@st.cache_resource(show_spinner=False)
def store(name: str, max_entries: int = 16) -> ProgressCache:
    """The server's store called ``name`` (e.g. ``"parallel"``, ``"validation"``)."""
    return ProgressCache(max_entries)


class _Bar:
    """A progress callback drawing one bar in its slot, which it fills only once called."""

    def __init__(self, text: str):
        self.text, self.slot = text, st.empty()

    def __call__(self, done: int, total: int) -> None:
        self.slot.progress(min(1.0, done / max(total, 1)), text=f"{self.text}: {done} of {total}")

    def waiting(self, position: int) -> None:
        """The job waits for a free worker process (``position`` 1: it starts next)."""
        ahead = "it starts next" if position == 1 else f"{position - 1} before it"
        self.slot.progress(0.0, text=f"{self.text}: waiting for a free worker ({ahead})")


def progress_bar(text: str) -> tuple[Progress, Callable[[], None]]:
    """A progress callback that draws a bar only once it is called (it also shows a job's
    place in the worker pool's queue: ``.waiting(position)``), and a function that removes
    the bar.  A stored result never calls the callback, so no bar flashes."""
    bar = _Bar(text)
    return bar, bar.slot.empty
