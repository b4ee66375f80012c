"""Jobs for tests/test_work_pool.py: importable by the pool's worker processes."""

import os
import time


def pid(progress=None) -> int:
    return os.getpid()


def started(seconds: float, progress=None) -> float:
    """When it started (time.time: comparable across processes), after sleeping."""
    start = time.time()
    time.sleep(seconds)
    return start


def counting(steps: int, progress=None) -> int:
    for i in range(1, steps + 1):
        time.sleep(0.25)
        progress(i, steps)
    return steps


def failing(message: str, progress=None):
    raise ValueError(message)


def dying(progress=None):
    os._exit(3)
