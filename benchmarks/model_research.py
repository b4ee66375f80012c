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
phases of steps 1-3, so it runs on the first two.  Metrics as
:func:`biomotion.validate`: the headline SEM over the moving angles (SD >= 1
deg across the cohort), and over all angles.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
import warnings

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # small products: threads only contend

import numpy as np
import pandas as pd

sys.path.insert(0, os.path.dirname(__file__))
from _report import write_json  # noqa: E402  (benchmarks/, beside this script)
import biomotion as bm  # noqa: E402
from biomotion.core._skeleton import TRANSLATION_VARIABLES, VARIABLES  # noqa: E402
from biomotion.evaluation._validation import (MOVING_SD_DEG, _evaluated, _folds,  # noqa: E402
                                              _least_squares, _numeric_inputs, _score)
from biomotion.model._mixed_cycles import inputs_from_meta  # noqa: E402

_IS_T = np.isin(VARIABLES, TRANSLATION_VARIABLES)
LANDMARKS = ("toe_off_phase", "left_strike_phase", "left_toe_off_phase")


# ----------------------------------------------------------------------------- candidates

def mean_cycle(train, meta):
    return np.broadcast_to(train.W.mean(0), (len(meta),) + train.W.shape[1:])


def _ls(train, meta, columns=None):
    x, xt = _numeric_inputs(train.meta), _numeric_inputs(meta)
    if columns is not None:
        x, xt = x[:, columns], xt[:, columns]
    flat = _least_squares(x, train.W.reshape(len(train), -1), xt)
    return flat.reshape((len(meta),) + train.W.shape[1:])


def least_squares_speed(train, meta):
    return _ls(train, meta, [4])


def least_squares(train, meta):
    return _ls(train, meta)


def _generator(preset, **params):
    def predict(train, meta):
        gen = bm.BioMotionGenerator.from_preset(preset, **params).fit(train)
        cols = ["sex", "height_m", "weight_kg", "speed_m_s"] + (["age"] if "age" in gen.factors_
                                                                 else [])
        return gen.predict(meta[cols])
    return predict


def _mixed(**params):
    def predict(train, meta):
        return bm.MixedCycleModel(**params).fit(train).predict(meta)
    return predict


_KS = (1, 2, 3, 4, 6, 8, 12, 16, None)


def _within_on_pcs(W, X, groups, k):
    Y = W.reshape(len(W), -1)
    mu = Y.mean(0)
    Vt = np.linalg.svd(Y - mu, full_matrices=False)[2][:k]
    reg = bm.MixedEffectsRegression(penalties=(np.inf,)).fit(X, (Y - mu) @ Vt.T, groups)
    return lambda Xn: reg.predict(Xn) @ Vt + mu


def pcs_by_cv(train, meta):
    """Within-runner speed effect on the first k PCs, k by inner leave-one-runner-out CV."""
    X, g = inputs_from_meta(train.meta), train.meta["subject"].to_numpy()
    Y = train.W.reshape(len(train), -1)
    err = np.zeros(len(_KS))
    for s in np.unique(g):
        tr, te = g != s, g == s
        for a, k in enumerate(_KS):
            err[a] += ((_within_on_pcs(train.W[tr], X[tr], g[tr], k)(X[te]) - Y[te]) ** 2).sum()
    k = _KS[int(np.argmin(err))]
    pred = _within_on_pcs(train.W, X, g, k)(inputs_from_meta(meta))
    return pred.reshape((len(meta),) + train.W.shape[1:])


def _periodic(W, t):
    from scipy.interpolate import CubicSpline

    N = W.shape[0]
    return CubicSpline(np.arange(N + 1) / N, np.vstack([W, W[:1]]), axis=0,
                       bc_type="periodic")(np.mod(t, 1.0))


def _warp(src, dst, s):
    """Piecewise-linear time warp taking landmarks ``dst`` to ``src`` (0 and 1 fixed)."""
    return np.interp(s, np.r_[0, dst, 1], np.r_[0, src, 1])


def registered(train, meta):
    """Landmark registration at toe-off, left strike and left toe-off; the warp from speed.

    Strides are registered to the training mean landmarks; the registered
    cycles and the landmarks are each predicted by least squares on speed, and
    the predicted cycle is warped back to the predicted landmarks.
    """
    N = train.W.shape[1]
    s = np.arange(N) / N
    L = train.meta[list(LANDMARKS)].to_numpy(float)
    T = L.mean(0)
    R = np.stack([_periodic(w, _warp(l, T, s)) for w, l in zip(train.W, L)])
    v = _numeric_inputs(train.meta)[:, [4]]
    vt = _numeric_inputs(meta)[:, [4]]
    Rh = _least_squares(v, R.reshape(len(R), -1), vt).reshape((len(meta),) + R.shape[1:])
    Lh = _least_squares(v, L, vt)
    return np.stack([_periodic(r, _warp(T, l, s)) for r, l in zip(Rh, Lh)])


BASELINES = {"mean_cycle": mean_cycle, "least_squares_speed": least_squares_speed,
             "least_squares": least_squares}
CANDIDATES = {
    "paper": _generator("paper"),
    "paper_subject_cv": _generator("paper", pls_cv="subject", select_inputs=True),
    "mixed_linear": _mixed(degrees=(1,), symmetry=False),
    "mixed_symmetric": _mixed(degrees=(1,)),
    "mixed": _mixed(),
    "pcs_by_cv": pcs_by_cv,
    "registered": registered,
}


# ----------------------------------------------------------------------------- scoring

def _coverage(train, test, pred):
    band = bm.MixedCycleModel().fit(train).band()
    lo, hi = band.bounds(pred)
    inside = (test.W >= lo) & (test.W <= hi)
    return inside[..., test.observed & ~_IS_T]


def evaluate(obs, models):
    """Leave-one-runner-out predictions of every model, scored; the mixed model's band coverage."""
    folds = _folds(obs, "loso")
    keep, _ = _evaluated(obs, obs)
    moving = keep & ~_IS_T & (obs.W.std(axis=(0, 1)) >= MOVING_SD_DEG)
    preds = {m: np.zeros(obs.W.shape) for m in models}
    fold_of = np.zeros(len(obs), int)
    inside, seconds = [], {m: 0.0 for m in models}
    for i, (tr, te) in enumerate(folds):
        train, test = obs.subset(tr), obs.subset(te)
        meta = obs.meta.iloc[te].reset_index(drop=True)
        for name, fn in models.items():
            t0 = time.perf_counter()
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                preds[name][te] = fn(train, meta)
            seconds[name] += time.perf_counter() - t0
        if "mixed" in models:
            inside.append(_coverage(train, test, preds["mixed"][te]))
        fold_of[te] = i
    rows = []
    for name in models:
        po, pc = _score(name, obs.W, preds[name], obs.meta, fold_of, keep, moving)
        a = pc[pc["kind"] == "angle"]
        m = a[a["moving"]]
        rows.append({"model": name, "sem_moving": m["sem"].mean(), "sem_all": a["sem"].mean(),
                     "rmse_moving": m["rmse"].mean(), "icc_curve": m["icc"].mean(),
                     "icc_observation": po["icc"].mean(), "seconds": seconds[name]})
    table = pd.DataFrame(rows).set_index("model")
    for b in BASELINES:
        table[f"vs_{b}"] = table["sem_moving"] / table.loc[b, "sem_moving"]
    coverage = float(np.concatenate(inside).mean()) if inside else float("nan")
    return table, coverage


def _cohort(name):
    obs, _ = bm.load_observations(name)
    return obs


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
        obs = _cohort(name)
        models = dict(BASELINES)
        for key, fn in CANDIDATES.items():
            if key == "registered" and not np.isfinite(
                    obs.meta.reindex(columns=list(LANDMARKS)).to_numpy(float)).all():
                continue
            models[key] = fn
        table, coverage = evaluate(obs, models)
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
