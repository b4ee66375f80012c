"""Which model predicts runners it has never seen?  Leave-one-runner-out, every candidate (issue 11).

Research record behind the ``mixed`` model: every candidate of issue 11 is
scored beside the grand mean cycle and both least-squares baselines, on the
same folds.  Every choice a candidate makes (penalty, degree, symmetry, number
of PCs) is made inside its fit by leave-one-runner-out CV of the *training*
runners only, so the figures are nested cross-validation: the held-out runner
never influences a choice.

    python benchmarks/model_research.py                 # all cohorts, tables on stdout
    python benchmarks/model_research.py --cohorts hamner2013 -o research.json
    python benchmarks/model_research.py --json          # the JSON report on stdout instead

Cohorts: ``hamner2013`` (needs ../shared/datasets), ``simulated-lab`` and
``bmc-ric``.  The registration candidate needs the toe-off and left-strike
phases of steps 1-3, so it runs on the first two.  Each candidate is a small
estimator (``fit(obs) -> self``, ``predict(meta)``, ``label``) handed to
:func:`biomotion.validate` as a baseline, so every figure is the library's own
scoring on the library's folds: the headline SEM over the moving angles (SD >= 1
deg across the cohort), and over all angles.
"""

from __future__ import annotations

import argparse
import os
import warnings

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # small products: threads only contend

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from sklearn.base import BaseEstimator  # noqa: E402

import biomotion as bm  # noqa: E402
from report import write_json  # noqa: E402  (benchmarks/, beside this script)

LANDMARKS = ("toe_off_phase", "left_strike_phase", "left_toe_off_phase")


# ----------------------------------------------------------------------------- candidates

class Generator(BaseEstimator):
    """A generator preset (with overrides) as a candidate."""

    def __init__(self, preset="paper", params=None):
        self.preset = preset
        self.params = params

    @property
    def label(self):
        return f"{self.preset} preset {self.params or ''}".strip()

    def fit(self, obs):
        self.gen_ = bm.BioMotionGenerator.from_preset(self.preset, **(self.params or {})).fit(obs)
        return self

    def predict(self, meta):
        return self.gen_.predict(meta[["age", "sex", "height_m", "weight_kg", "speed_m_s"]]
                                 if "age" in self.gen_.factors_ else
                                 meta[["sex", "height_m", "weight_kg", "speed_m_s"]])


class Mixed(BaseEstimator):
    """The mixed model of the cycles, directly (``bm.MixedCycleModel``)."""

    def __init__(self, degrees=(1, 2), symmetry=True):
        self.degrees = degrees
        self.symmetry = symmetry

    @property
    def label(self):
        return f"mixed model, degrees {self.degrees}, symmetry {self.symmetry}"

    def fit(self, obs):
        self.model_ = bm.MixedCycleModel(degrees=self.degrees, symmetry=self.symmetry).fit(obs)
        return self

    def predict(self, meta):
        return self.model_.predict(meta)


_KS = (1, 2, 3, 4, 6, 8, 12, 16, None)


def _within_on_pcs(W, X, groups, k):
    Y = W.reshape(len(W), -1)
    mu = Y.mean(0)
    Vt = np.linalg.svd(Y - mu, full_matrices=False)[2][:k]
    reg = bm.MixedEffectsRegression(penalties=(np.inf,)).fit(X, (Y - mu) @ Vt.T, groups)
    return lambda Xn: reg.predict(Xn) @ Vt + mu


class PCsByCV(BaseEstimator):
    """Within-runner speed effect on the first k PCs, k by inner leave-one-runner-out CV."""

    label = "within-runner speed on k PCs (k by inner CV)"

    def fit(self, obs):
        X, g = bm.design_matrix(obs.meta), obs.meta["subject"].to_numpy()
        Y = obs.W.reshape(len(obs), -1)
        err = np.zeros(len(_KS))
        for s in np.unique(g):
            tr, te = g != s, g == s
            for a, k in enumerate(_KS):
                err[a] += ((_within_on_pcs(obs.W[tr], X[tr], g[tr], k)(X[te]) - Y[te]) ** 2
                           ).sum()
        self.k_ = _KS[int(np.argmin(err))]
        self.predict_ = _within_on_pcs(obs.W, X, g, self.k_)
        self.shape_ = obs.W.shape[1:]
        return self

    def predict(self, meta):
        return self.predict_(bm.design_matrix(meta)).reshape((len(meta),) + self.shape_)


def _periodic(W, t):
    from scipy.interpolate import CubicSpline

    N = W.shape[0]
    return CubicSpline(np.arange(N + 1) / N, np.vstack([W, W[:1]]), axis=0,
                       bc_type="periodic")(np.mod(t, 1.0))


def _warp(src, dst, s):
    """Piecewise-linear time warp taking landmarks ``dst`` to ``src`` (0 and 1 fixed)."""
    return np.interp(s, np.r_[0, dst, 1], np.r_[0, src, 1])


class Registered(BaseEstimator):
    """Landmark registration at toe-off, left strike and left toe-off; the warp from speed.

    Strides are registered to the training mean landmarks; the registered
    cycles and the landmarks are each predicted by least squares on speed, and
    the predicted cycle is warped back to the predicted landmarks.
    """

    label = "landmark registration, least squares on speed"

    def fit(self, obs):
        N = obs.W.shape[1]
        self.s_ = np.arange(N) / N
        L = obs.meta[list(LANDMARKS)].to_numpy(float)
        self.T_ = L.mean(0)
        R = np.stack([_periodic(w, _warp(l, self.T_, self.s_)) for w, l in zip(obs.W, L)])
        self.cycles_ = bm.LeastSquares(("speed_m_s",)).fit(
            bm.Observations(R, obs.meta, obs.observed))
        v = bm.design_matrix(obs.meta)[:, [3]]
        A = np.column_stack([np.ones(len(v)), v])
        self.landmark_coef_ = np.linalg.lstsq(A, L, rcond=None)[0]
        return self

    def predict(self, meta):
        v = bm.design_matrix(meta)[:, [3]]
        Rh = self.cycles_.predict(meta)
        Lh = np.column_stack([np.ones(len(v)), v]) @ self.landmark_coef_
        return np.stack([_periodic(r, _warp(self.T_, l, self.s_)) for r, l in zip(Rh, Lh)])


CANDIDATES = {
    "paper_subject_cv": Generator("paper", {"pls_cv": "subject", "select_inputs": True}),
    "mixed_linear": Mixed(degrees=(1,), symmetry=False),
    "mixed_symmetric": Mixed(degrees=(1,)),
    "pcs_by_cv": PCsByCV(),
    "registered": Registered(),
}
_COLUMNS = {"sem_moving": "sem_per_curve_deg", "sem_all": "sem_per_curve_deg_all",
            "rmse_moving": "rmse_per_curve_deg", "icc_curve": "icc_per_curve",
            "icc_observation": "icc_per_observation"}


# ----------------------------------------------------------------------------- scoring

def evaluate(obs, candidates):
    """Leave-one-runner-out: the mixed generator, the paper's, every candidate and baseline.

    Returns the table (one row per model) and the mixed model's pointwise band coverage
    over every scored angle sample.
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = bm.validate(obs, "loso", preset="mixed", compare=("paper",),
                          baselines={**bm.BASELINES, **candidates})
    stats = res.stats().set_index(["metric", "model"])["mean"]
    table = pd.DataFrame({col: [stats[(metric, m)] for m in res.models]
                          for col, metric in _COLUMNS.items()},
                         index=pd.Index(["mixed" if m == "generator" else m
                                         for m in res.models], name="model"))
    table["seconds"] = [res.seconds[m] for m in res.models]
    for b in bm.BASELINES:
        table[f"vs_{b}"] = table["sem_moving"] / table.loc[b, "sem_moving"]
    pointwise = res.band_coverage[res.band_coverage["kind"] == "pointwise"]
    cover = pointwise.set_index(["model", "group"])["coverage"]
    return table, float(cover[("generator", "all")])


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cohorts", nargs="+", default=["hamner2013", "simulated-lab",
                                                         "bmc-ric"])
    parser.add_argument("--json", action="store_true", help="JSON on stdout, no tables")
    parser.add_argument("-o", "--output", help="also write the JSON report here")
    args = parser.parse_args(argv)

    report = {"protocol": "leave-one-runner-out (nested: every choice inside the fit)",
              "cohorts": {}}
    for name in args.cohorts:
        obs, _ = bm.load_observations(name)
        has_landmarks = np.isfinite(obs.meta.reindex(columns=list(LANDMARKS)).to_numpy(float)
                                    ).all()
        candidates = {k: c for k, c in CANDIDATES.items()
                      if k != "registered" or has_landmarks}
        table, coverage = evaluate(obs, candidates)
        if not args.json:
            print(f"\n{name}: {len(obs)} strides, {obs.meta['subject'].nunique()} runners; "
                  f"the mixed model's 90 % band covers {100 * coverage:.1f} % of held-out "
                  "angle samples", flush=True)
            print(table.round(4).to_string(), flush=True)
        report["cohorts"][name] = {"n_observations": len(obs),
                                   "n_runners": int(obs.meta["subject"].nunique()),
                                   "band_coverage": coverage,
                                   "table": table.reset_index().to_dict(orient="records")}
    text = write_json(report, args.output)
    if args.json:
        print(text)


if __name__ == "__main__":
    main()
