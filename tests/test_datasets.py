"""Named cohorts: list, load, cache; the default simulated lab through steps 1-3.

The default lab (18 runners) is generated once per session into a temporary cache;
it checks the paper's 105 observations, the planted sex effect and, when
../shared is present, the realism figures against the real Hamner means.
"""

import json

import numpy as np
import pytest

import biomotion
from biomotion.datasets._calibration import EFFECTS, realism_table, stance_peaks, trial_mean_strides
from biomotion.datasets._registry import cache_dir

FLEXION = ("RightUpperLeg.z", "RightLowerLeg.z", "RightFoot.z",
           "LeftUpperLeg.z", "LeftLowerLeg.z", "LeftFoot.z")


@pytest.fixture(scope="module")
def default_lab(tmp_path_factory):
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("BIOMOTION_CACHE", str(tmp_path_factory.mktemp("cache")))
        cohort = biomotion.load_cohort("simulated-lab")
        # a fresh run of steps 1-3 (load_observations would answer from the bundle)
        obs, report = biomotion.extract_observations(cohort, n_samples=50)
        truth = json.loads((cohort.root / "truth.json").read_text())
        again_obs, again_report = biomotion.load_observations("simulated-lab")
        yield obs, report, cohort, truth, (again_obs, again_report)


def test_list_cohorts():
    table = biomotion.list_cohorts()
    assert list(table.name) == ["simulated-lab", "bmc-ric", "hamner2013"]
    assert {"kind", "license", "citation", "available", "location"} <= set(table.columns)
    assert table.set_index("name").loc["simulated-lab", "available"]


def test_unknown_name():
    with pytest.raises(KeyError, match="unknown cohort 'nope'; expected one of simulated-lab"):
        biomotion.load_cohort("nope")


def test_cache_dir_follows_environment(monkeypatch, tmp_path):
    monkeypatch.delenv("BIOMOTION_CACHE", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert cache_dir() == tmp_path / "biomotion"
    monkeypatch.setenv("BIOMOTION_CACHE", str(tmp_path / "x"))
    assert cache_dir() == tmp_path / "x"


def test_bmc_ric_is_bundled_with_its_license():
    cohort = biomotion.load_cohort("bmc-ric")
    assert len(cohort) == 46
    assert cohort.meta.height_m.between(1.4, 2.1).all()
    folder = cohort.root
    assert "Creative Commons" in (folder / "LICENSE.txt").read_text()
    assert "PeerJ 5:e3298" in (folder / "README.md").read_text()
    trial = cohort.load_trial(0)
    assert trial.values.shape[1:] == (100, 72)


def test_hamner_read_in_place(hamner_dir):
    cohort = biomotion.load_cohort("hamner2013")
    assert len(cohort) == 32 and cohort.root == hamner_dir.resolve()


@pytest.mark.slow  # default_lab: a fresh simulated lab
def test_default_lab_keeps_105_and_rejects_the_right_ones(default_lab):
    obs, report, cohort, truth, _ = default_lab
    assert len(cohort) == 111 and len(obs) == 105 == truth["expected_observations"]
    status = report.table.set_index(["subject", "trial"]).status
    for t in truth["trials"]:
        got = status[(t["subject"], t["trial"])]
        want = {"": "kept", "glitch": "rejected"}.get(t["artefact"], "failed")
        assert got == want, (t["file"], t["artefact"], got)


def test_committed_bundle_key_is_current():
    """The bundle answers for this code (its key.txt is the cache key); its content is
    checked against a fresh run below."""
    from biomotion.datasets._registry import _bundled

    assert _bundled("simulated-lab", 50), "bundle key is stale: run scripts/bundle_simulated_lab.py"


@pytest.mark.slow  # default_lab: a fresh simulated lab
def test_committed_bundle_is_current(default_lab):
    """data/simulated-lab/bundle equals a fresh run (rebuild: scripts/bundle_simulated_lab.py)."""
    obs, report, cohort, _, (bundled_obs, bundled_report) = default_lab
    np.testing.assert_allclose(bundled_obs.W, obs.W, atol=5e-7)  # written to 6 decimals
    assert list(bundled_report.table.status) == list(report.table.status)
    assert list(bundled_obs.meta.subject) == list(obs.meta.subject)
    np.testing.assert_allclose(bundled_obs.meta.stride_duration_s, obs.meta.stride_duration_s,
                               atol=5e-7)
    table = biomotion.cohort_table("simulated-lab")
    assert list(table.columns) == list(cohort.meta.columns)
    assert list(table.file) == [str(f) for f in cohort.meta.file]


@pytest.mark.slow  # steps 1-3 on BMC-RIC
def test_observations_cache_is_reused(tmp_path, monkeypatch):
    monkeypatch.setenv("BIOMOTION_CACHE", str(tmp_path))
    first = biomotion.load_observations("bmc-ric")
    assert (tmp_path / biomotion.datasets._registry._cache_key() / "observations").is_dir()
    again = biomotion.load_observations("bmc-ric")
    np.testing.assert_allclose(again[0].W, first[0].W, atol=1e-9)
    assert list(again[1].table.status) == list(first[1].table.status)


def _female_effect(obs):
    """Sex coefficient of peak stance hip adduction ~ 1 + female + v + v^2 (deg), and its SE.

    SE from runner-level residual means (observations of one runner are not independent).
    """
    peaks = np.array([stance_peaks(w)["peak_hip_adduction_deg"] for w in obs.W])
    v = obs.meta.speed_m_s.to_numpy(float)
    female = (obs.meta.sex == "F").to_numpy(float)
    X = np.column_stack([np.ones_like(v), female, v, v ** 2])
    beta = np.linalg.lstsq(X, peaks, rcond=None)[0]
    resid = peaks - X @ beta
    runner = obs.meta.subject.to_numpy()
    means = {s: resid[runner == s].mean() + beta[1] * female[runner == s][0] for s in set(runner)}
    sexes = {s: female[runner == s][0] for s in set(runner)}
    f = np.array([m for s, m in means.items() if sexes[s]])
    m = np.array([m for s, m in means.items() if not sexes[s]])
    se = np.sqrt(f.var(ddof=1) / len(f) + m.var(ddof=1) / len(m))
    return beta[1], se


@pytest.mark.slow  # default_lab: a fresh simulated lab
def test_planted_sex_effect_recovered(default_lab):
    obs, *_ = default_lab
    estimate, se = _female_effect(obs)
    planted = EFFECTS["female_peak_hip_adduction_deg"]
    assert abs(estimate - planted) < 2.5 * se, (estimate, se)
    assert estimate > 0


@pytest.mark.slow  # default_lab: a fresh simulated lab
def test_realism_against_hamner(default_lab, hamner_dir):
    obs, *_ = default_lab
    hamner = biomotion.read_hamner(hamner_dir)
    real, _ = biomotion.extract_observations(hamner, rom_limits={})
    means, meta = trial_mean_strides(hamner)
    table = realism_table(obs, real, means, meta, FLEXION)
    assert len(table) == 4 * len(FLEXION)
    assert (table.rms_diff_deg <= 3.0).all(), table[table.rms_diff_deg > 3.0]
    ratio = table.sim_spread_deg / table.real_spread_deg
    assert ratio.between(0.6, 1.5).all(), table.assign(ratio=ratio)
