"""Validations cached by what determines them (issue 24, items 1-2): the PCs each fold
retains, not the seed; stored on disk without pickle; precomputed by `biomotion cache --warm`."""

from __future__ import annotations

import pandas as pd
import pytest

import biomotion as bm
from biomotion.cli import _cache as cli_cache
from biomotion.cli import main
from biomotion.evaluation import _store

PRESET, PROTOCOL = "pls-runner", "loso"


@pytest.fixture(scope="module")
def obs():
    return bm.load_observations("simulated-lab")[0]


@pytest.fixture
def counted(monkeypatch):
    """The number of validations actually computed (bm.stored_validate's calls of validate)."""
    calls = []
    real = _store.validate
    monkeypatch.setattr(_store, "validate", lambda *a, **k: calls.append(k) or real(*a, **k))
    return calls


def _params(seed: int) -> dict:
    return {"pa_iterations": 1000, "random_state": seed}


def test_two_seeds_that_retain_the_same_pcs_share_one_validation(obs, tmp_path, counted):
    counts = {s: bm.fold_components(obs, PROTOCOL, preset=PRESET, generator_params=_params(s))
              for s in (0, 1)}
    assert counts[0] == counts[1] and len(counts[0]) == obs.meta["subject"].nunique()
    first, stored_first = bm.stored_validate(obs, PROTOCOL, preset=PRESET,
                                             generator_params=_params(0), sample_seed=0,
                                             folder=tmp_path)
    second, stored_second = bm.stored_validate(obs, PROTOCOL, preset=PRESET,
                                               generator_params=_params(1), sample_seed=0,
                                               folder=tmp_path)
    assert (stored_first, stored_second) == (False, True) and len(counted) == 1
    assert len(list(tmp_path.glob("*.npz"))) == 1
    # the claim the key rests on: seed 1 computed afresh gives the stored result exactly
    fresh = bm.validate(obs, PROTOCOL, preset=PRESET, generator_params=_params(1),
                        sample_seed=0)
    pd.testing.assert_frame_equal(fresh.per_curve, second.per_curve)
    pd.testing.assert_frame_equal(fresh.per_observation, second.per_observation)
    pd.testing.assert_frame_equal(fresh.stats(), second.stats())
    # the folds run in two threads: their warnings arrive in either order
    assert set(fresh.notes) == set(second.notes) == set(first.notes)


def test_the_key_holds_what_determines_a_run_and_not_the_seed(obs):
    ident = bm.validation_identity(obs, PROTOCOL, preset=PRESET, generator_params=_params(3),
                                   sample_seed=0, components=(10,) * 35)
    assert ident["components"] == [10] * 35 and "random_state" not in str(ident["params"])
    assert len(ident["data"]) == 16 and ident["protocol"] == PROTOCOL
    mixed = bm.validation_identity(obs, PROTOCOL, preset="mixed", generator_params=_params(3))
    assert "components" not in mixed and mixed == bm.validation_identity(
        obs, PROTOCOL, preset="mixed", generator_params=_params(9))
    matched = bm.validation_identity(obs, PROTOCOL, preset="matched",
                                     generator_params={"random_state": 4})
    assert matched["params"] == {"random_state": 4}  # a data-driven null: by its seed
    other = bm.validation_identity(obs.subset(range(60)), PROTOCOL, preset="mixed")
    assert other["data"] != mixed["data"]


def test_a_stored_validation_reads_back_exactly(obs, tmp_path):
    res = bm.validate(obs.subset(range(40)), "loso", preset="mixed", sample_seed=0)
    back = bm.load_validation(bm.save_validation(res, tmp_path / "v.npz"))
    for name in ("per_observation", "per_curve", "duration", "band_coverage"):
        pd.testing.assert_frame_equal(getattr(res, name), getattr(back, name))
    for name in ("predictions", "samples"):
        assert list(getattr(res, name)) == list(getattr(back, name))
        for model, values in getattr(res, name).items():
            assert (getattr(back, name)[model] == values).all()
    assert back.summary() == res.summary() and back.notes == res.notes
    assert [list(f) for f in back.folds] == [list(f) for f in res.folds]
    assert [p.name for p in tmp_path.iterdir()] == ["v.npz"]  # no temporary file left
    (tmp_path / "bad.npz").write_bytes(b"not a zip")
    with pytest.raises(Exception):  # noqa: B017 - numpy's own error for a non-npz
        bm.load_validation(tmp_path / "bad.npz")


def test_the_app_computes_one_validation_for_two_seeds(monkeypatch, tmp_path, counted):
    from biomotion_app import _progress_cache
    from biomotion_app import _shared as sh

    monkeypatch.setenv("BIOMOTION_CACHE", str(tmp_path))  # a fresh disk store
    _progress_cache.store.clear()  # a fresh server
    args = ("simulated-lab", sh.N_SAMPLES, PROTOCOL, PRESET, 1000)
    _, stored0 = sh.validation_run(*args, 0)
    _, stored1 = sh.validation_run(*args, 1)
    assert (stored0, stored1) == (False, True) and len(counted) == 1
    _progress_cache.store.clear()  # a restarted (or second) server process
    _, stored = sh.validation_run(*args, 2)
    assert stored and len(counted) == 1
    _progress_cache.store.clear()


def test_cache_warm_precomputes_what_the_app_reads(monkeypatch, tmp_path, capsys, counted):
    from biomotion_app import _progress_cache
    from biomotion_app import _shared as sh

    assert cli_cache.WARM_PRESETS == sh.INTERACTIVE_PRESETS  # the app's methods and settings
    assert cli_cache._WARM_SETTINGS == {"pa_iterations": sh.DEFAULT_PA_ITERATIONS,
                                        "random_state": 0}
    assert (cli_cache._WARM_N, cli_cache._WARM_SAMPLE_SEED) == (sh.N_SAMPLES, sh.SAMPLE_SEED)
    monkeypatch.setenv("BIOMOTION_CACHE", str(tmp_path))
    monkeypatch.setattr(cli_cache, "WARM_PRESETS", (PRESET,))
    monkeypatch.setattr(cli_cache, "WARM_PROTOCOLS", (PROTOCOL,))
    assert main(["cache", "--warm", "--cohort", "simulated-lab"]) == 0
    out = capsys.readouterr().out
    assert "simulated-lab loso pls-runner: computed and stored" in out and len(counted) == 1
    assert main(["cache", "--warm", "--cohort", "simulated-lab"]) == 0
    assert "already stored" in capsys.readouterr().out and len(counted) == 1
    _progress_cache.store.clear()
    _, stored = sh.validation_run("simulated-lab", sh.N_SAMPLES, PROTOCOL, PRESET,
                                  sh.DEFAULT_PA_ITERATIONS, 5)
    assert stored and len(counted) == 1
    _progress_cache.store.clear()
    assert main(["cache"]) == 0
    assert "(current)" in capsys.readouterr().out  # the entry with validations is biomotion's
    assert main(["cache", "--warm", "--cohort", "nowhere"]) == 2


def test_the_page_says_when_it_shows_a_stored_result():
    from _app import app

    from biomotion_app import validation as page

    app("validation")  # computes the runs, or reads them from the store
    at = app("validation")  # another student, the same settings
    assert not at.exception and not at.error
    shown = " ".join(c.value for c in at.caption)
    assert "Stored result (mixed, pls-runner, paper): computed once on this server" in shown
    assert "seeds that retain the same PCs share it" in shown
    assert page.stored_text({"mixed": False}, False) == ""
