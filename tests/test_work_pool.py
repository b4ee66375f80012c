"""The app's worker pool (biomotion_app._work_pool): work in other processes, shared by key,
round robin between sessions, bounded, with queue position and progress."""

import os

import _pool_jobs as jobs
import numpy as np
import pandas as pd
import pytest

from biomotion_app._work_pool import ServerBusy, WorkPool, workers_from_environment


@pytest.fixture(scope="module")
def pool():
    p = WorkPool(workers=1, max_waiting=8, max_per_session=4)
    yield p
    p.shutdown()


def test_runs_in_a_worker_process(pool):
    assert pool.run("pid", "s1", jobs.pid) != os.getpid()


def test_same_key_is_one_job(pool):
    a = pool.submit("same", "s1", jobs.started, 0.5)
    b = pool.submit("same", "s2", jobs.started, 0.5)
    assert a is b
    assert pool.wait(a) == pool.wait(b)
    # Asked for again once done: its result (the asker may have left while it ran).
    assert pool.submit("same", "s3", jobs.started, 0.5) is a


def test_finished_jobs_are_kept_a_while(monkeypatch):
    import biomotion_app._work_pool as wp

    p = WorkPool(workers=1)
    try:
        first = p.run("kept", "s1", jobs.started, 0.0)
        assert p.run("kept", "s2", jobs.started, 0.0) == first
        for i in range(wp.KEEP_JOBS):  # pushed out by newer ones
            p.run(f"other{i}", "s1", jobs.started, 0.0)
        assert p.run("kept", "s1", jobs.started, 0.0) > first
        monkeypatch.setattr(wp, "KEEP_S", 0.0)  # and after KEEP_S
        again = p.run("other7", "s1", jobs.started, 0.0)
        assert p.run("other7", "s1", jobs.started, 0.0) > again
        with pytest.raises(ValueError, match="not kept"):  # failures are not kept
            p.run("bad", "s1", jobs.failing, "not kept")
        with pytest.raises(ValueError, match="asked again"):
            p.run("bad", "s1", jobs.failing, "asked again")
    finally:
        p.shutdown()


def test_round_robin_between_sessions(pool):
    blocker = pool.submit("blocker", "s0", jobs.started, 1.0)
    a = [pool.submit(f"a{i}", "A", jobs.started, 0.05) for i in range(3)]
    b = pool.submit("b0", "B", jobs.started, 0.05)
    # A asked first, for three runs; B's one run starts second, not fourth.
    assert [pool.position(j) for j in (*a, b)] == [1, 3, 4, 2]
    starts = {name: pool.wait(j) for name, j in (("a0", a[0]), ("a1", a[1]), ("a2", a[2]),
                                                    ("b0", b))}
    pool.wait(blocker)
    assert sorted(starts, key=starts.get) == ["a0", "b0", "a1", "a2"]
    assert pool.position(b) == 0


def test_position_then_progress_reach_the_caller(pool):
    pool.submit("ahead", "s0", jobs.started, 0.6)
    seen = []
    assert pool.run("count", "s1", jobs.counting, 4,
                    update=lambda job, position: seen.append((position, job.done,
                                                              job.total))) == 4
    positions = [p for p, _, _ in seen]
    assert positions[0] == 1 and 0 in positions  # waited first, then ran
    done = [d for p, d, _ in seen if p == 0]
    assert done == sorted(done) and max(done) >= 2  # progress relayed as it ran


def test_errors_reach_the_caller(pool):
    with pytest.raises(ValueError, match="row 3: bad"):
        pool.run("fail", "s1", jobs.failing, "row 3: bad")
    assert pool.run("after-fail", "s1", jobs.pid) > 0


def test_a_dead_worker_is_reported_and_replaced():
    p = WorkPool(workers=1)
    try:
        with pytest.raises(RuntimeError, match="worker process stopped"):
            p.run("die", "s1", jobs.dying)
        assert p.run("after", "s1", jobs.pid) > 0
    finally:
        p.shutdown()


def test_bounds_refuse_with_a_reason():
    p = WorkPool(workers=1, max_waiting=3, max_per_session=2)
    try:
        p.submit("run", "s0", jobs.started, 1.0)  # running: not waiting
        p.submit("w1", "s1", jobs.started, 0.0)
        p.submit("w2", "s1", jobs.started, 0.0)
        with pytest.raises(ServerBusy, match="you already have 2 computations"):
            p.submit("w3", "s1", jobs.started, 0.0)
        p.submit("w4", "s2", jobs.started, 0.0)
        with pytest.raises(ServerBusy, match="busy: 3 computations are waiting"):
            p.submit("w5", "s3", jobs.started, 0.0)
        # Joining a job already queued is never refused.
        assert p.submit("w1", "s9", jobs.started, 0.0).session == "s1"
    finally:
        p.shutdown()


@pytest.mark.parametrize("value, expected", [("0", 0), ("3", 3), (" 2 ", 2)])
def test_workers_from_environment(value, expected):
    assert workers_from_environment(value) == expected


@pytest.mark.parametrize("value, match", [("two", "expected a whole number"),
                                          ("-1", "expected 0"), ("65", "expected 0")])
def test_workers_from_environment_refuses(value, match):
    with pytest.raises(ValueError, match=f"BIOMOTION_WORKERS=.*{match}"):
        workers_from_environment(value)


def test_workers_default(monkeypatch):
    monkeypatch.delenv("BIOMOTION_WORKERS", raising=False)
    assert 1 <= workers_from_environment() <= 4


@pytest.mark.slow
def test_the_app_validates_in_a_worker(monkeypatch, tmp_path):
    """A validation the app asks for runs in a worker process, reports its progress, lands
    in the disk store, and is the run the page's own thread reads back."""
    import pandas as pd

    from biomotion_app import _progress_cache
    from biomotion_app import _shared as sh

    monkeypatch.setenv("BIOMOTION_CACHE", str(tmp_path))  # before the workers start
    p = WorkPool(workers=1)
    try:
        monkeypatch.setattr(sh, "work_pool", lambda: p)
        _progress_cache.store.clear()
        seen = []
        args = ("simulated-lab", sh.N_SAMPLES, "loso", "paper", 1000, 0)
        res, stored = sh.validation_run(*args, lambda done, total: seen.append((done, total)))
        assert not stored and seen and {total for _, total in seen} == {res.n_folds}
        assert list(tmp_path.rglob("*.npz")), "the worker stored nothing"
        monkeypatch.setattr(sh, "work_pool", lambda: None)  # now read here, in this thread
        _progress_cache.store.clear()
        again, stored = sh.validation_run(*args)
        assert stored
        pd.testing.assert_frame_equal(again.per_curve, res.per_curve)
    finally:
        _progress_cache.store.clear()
        p.shutdown()


def test_a_worker_importing_the_app_does_not_run_it(monkeypatch):
    """spawn imports the parent's main script (app.py under Streamlit) as __mp_main__ in
    every worker: that must define the app, not run it (which would start a pool in the
    worker, and so on)."""
    import runpy
    from pathlib import Path

    import streamlit as st

    def refuse(*args, **kwargs):
        raise AssertionError("a worker ran the app")

    monkeypatch.setattr(st, "set_page_config", refuse)
    app = Path(__file__).resolve().parents[1] / "app.py"
    assert callable(runpy.run_path(str(app), run_name="__mp_main__")["main"])
    with pytest.raises(AssertionError, match="a worker ran the app"):
        runpy.run_path(str(app), run_name="__main__")


@pytest.fixture(scope="module")
def lab_generator():
    import biomotion as bm

    obs = bm.load_observations("simulated-lab")[0]
    return bm.BioMotionGenerator.from_preset("paper", pa_iterations=100).fit(obs)


INPUTS = {"age": 30.0, "sex": "F", "height_m": 1.68, "speed_m_s": 3.6, "weight_kg": 60.0,
          "bmi": None}


def test_a_worker_asks_for_the_model_once(lab_generator):
    from biomotion_app import _jobs

    key = ("test-model",)
    _jobs._MODELS.pop(key, None)
    assert _jobs.generator_view(key, None, INPUTS, None) == _jobs.NEED_MODEL
    first = _jobs.generator_view(key, lab_generator, INPUTS, None)
    again = _jobs.generator_view(key, None, INPUTS, None)  # held now
    np.testing.assert_array_equal(again["written"].values, first["written"].values)
    assert set(first) == {"cycle", "messages", "loop", "written", "report", "corrections"}
    assert (first["report"]["kind"] == "stance").sum() >= 5  # complete stances of 3 cycles
    _jobs._MODELS.pop(key, None)


def test_the_generator_page_view_from_a_worker_is_the_one_made_here(monkeypatch,
                                                                    lab_generator):
    """A slider move's motion computed in a view worker (the model sent once) equals the
    one computed in the page's thread, the individual's seed included."""
    from biomotion_app import _shared as sh

    here = sh.generator_view(lab_generator, INPUTS, 7)  # no pool in the tests
    p = WorkPool(workers=1)
    try:
        monkeypatch.setattr(sh, "view_pool", lambda: p)
        monkeypatch.setattr(sh, "current_generator_key", lambda: ("lab", "paper", 100, 0))
        for _ in range(2):  # the first sends the model, the second finds it held
            there = sh.generator_view(lab_generator, INPUTS, 7)
            np.testing.assert_allclose(there["written"].values, here["written"].values,
                                       rtol=0, atol=1e-12)
            assert there["cycle"].style.seed == 7
            pd.testing.assert_frame_equal(there["report"], here["report"])
    finally:
        p.shutdown()


def test_a_server_preloads_what_the_validation_page_opens_with(monkeypatch):
    """At its first page view a server with a pool reads the runs the Validation page
    shows first (its default protocol, each preset it runs at once, the default settings),
    in the background; without a pool (these tests) it does nothing."""
    from biomotion_app import _shared as sh
    from biomotion_app import validation as page

    asked = []
    monkeypatch.setattr(sh, "validation_run", lambda *args: asked.append(args))
    sh.preload_validations.clear()
    assert sh.preload_validations() is None  # BIOMOTION_WORKERS=0
    sh.preload_validations.clear()
    monkeypatch.setattr(sh, "work_pool", lambda: object())
    sh.preload_validations().join(10)
    sh.preload_validations.clear()
    assert sh.PRELOAD_PROTOCOL == next(iter(page.PROTOCOLS))  # the page's default
    assert asked == [(sh.DEFAULT_COHORT, sh.N_SAMPLES, sh.PRELOAD_PROTOCOL, preset,
                      sh.DEFAULT_PA_ITERATIONS, 0)
                     for preset in page.instant_presets(sh.PRELOAD_PROTOCOL)]
