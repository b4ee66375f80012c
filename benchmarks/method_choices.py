"""The measured effect of each statistical choice (docs/model.md, "Every deviation").

Usage (from the repository root)::

    python benchmarks/method_choices.py pa          # retained PCs per cohort and null (~2 min)
    python benchmarks/method_choices.py gender      # trial- vs runner-level gender tests
    python benchmarks/method_choices.py choices     # PLS scaling, Q^2 threshold, null, 64 variables
    python benchmarks/method_choices.py headline    # validation headlines, three cohorts (~5 min)
    python benchmarks/method_choices.py stride      # the paper's middle stride vs ours (~1 min)

Every figure is printed as a markdown table; the cohorts are the bundled
ones (hamner2013 is read in place from ../shared/datasets when present).
"""

from __future__ import annotations

import sys
import time
import warnings

import numpy as np
import pandas as pd

import biomotion as bm

COHORTS = ("simulated-lab", "bmc-ric", "hamner2013")


def _cohorts():
    for name in COHORTS:
        try:
            yield name, bm.load_observations(name)[0]
        except (bm.DataError, FileNotFoundError, OSError) as exc:  # hamner2013 may be absent
            print(f"{name}: skipped ({exc})")


def parallel_counts() -> None:
    """Retained PCs per cohort and null, and how much they move with seed and quantile."""
    rows = []
    for name, obs in _cohorts():
        for method, null in (("covariance", "identity"), ("covariance", "variances"),
                             ("covariance", "permutation"), ("correlation", "identity"),
                             ("correlation", "permutation")):
            start = time.perf_counter()
            res = bm.parallel_analysis(obs, n_iter=1000, random_state=0, method=method,
                                       null=null)
            seconds = time.perf_counter() - start
            seeds = [bm.parallel_analysis(obs, n_iter=200, random_state=s, method=method,
                                          null=null).n_retained for s in range(1, 6)]
            quantiles = [bm.parallel_analysis(obs, n_iter=200, quantile=q, method=method,
                                              null=null).n_retained for q in (0.5, 0.99)]
            k = res.n_retained
            gap = (res.observed[k] / res.random[k] - 1) if k < len(res.random) else np.nan
            rows.append({
                "cohort": name, "n x p": f"{res.n_observations} x {res.n_variables}",
                "decomposition": method, "null": null, "retained (1000 it., q 0.95)": k,
                "seeds 1-5 (200 it.)": ",".join(map(str, seeds)),
                "q 0.5 / 0.99": "/".join(map(str, quantiles)),
                "next PC vs threshold": f"{100 * gap:+.0f} %",
                "threshold spread (sd/mean, PC1)": f"{np.nan:.1%}",
                "seconds": round(seconds, 2)})
            spectra = bm.null_spectra(obs, n_iter=200, method=method, null=null)
            rows[-1]["threshold spread (sd/mean, PC1)"] = \
                f"{spectra[:, 0].std() / spectra[:, 0].mean():.1%}"
            print(rows[-1], flush=True)
    print(pd.DataFrame(rows).to_markdown(index=False))


def gender() -> None:
    obs, _ = bm.load_observations("simulated-lab")
    gen = bm.BioMotionGenerator.from_preset("pls-runner").fit(obs)
    table = gen.gender_table(mixed=True)
    cols = ["PC", "b", "F_trial", "p_trial", "b_runner", "F_runner", "p_runner", "p_mixed",
            "runner_icc", "in_model"]
    print(table[cols].to_markdown(index=False, floatfmt=".3g"))
    print(gen.summary())
    _planted_hip_adduction(obs)


def _planted_hip_adduction(obs) -> None:
    """Generated women minus men, peak stance right hip adduction, at equal other inputs."""
    j = bm.VARIABLES.index("RightUpperLeg.x")
    stance = slice(0, int(0.35 * obs.n_samples) + 1)
    for preset in ("paper", "pls-runner"):
        gen = bm.BioMotionGenerator.from_preset(preset).fit(obs)
        base = {"age": 31.0, "height_m": 1.72, "weight_kg": 70.0, "speed_m_s": 3.5}
        f = gen.cycle(sex="F", **base).values[stance, j].max()
        m = gen.cycle(sex="M", **base).values[stance, j].max()
        diff = gen.predict(pd.DataFrame([{**base, "sex": "F"}, {**base, "sex": "M"}]))
        knee = bm.VARIABLES.index("RightLowerLeg.z")
        rms_knee = np.sqrt(((diff[0, :, knee] - diff[1, :, knee]) ** 2).mean())
        print(f"{preset}: generated F - M peak stance hip adduction {f - m:+.2f} deg "
              f"(planted +4.0, +3.0 in the drawn runners); knee flexion F - M RMS "
              f"{rms_knee:.2f} deg (nothing planted)")


def _val(obs, protocol, **params):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = bm.validate(obs, protocol, generator_params=params)
    s = res.stats().set_index(["metric", "model"])["mean"]
    d = res.duration_stats().set_index("model") if len(res.duration_stats()) else None
    return {"SEM moving": s[("sem_per_curve_deg", "generator")],
            "RMSE moving": s[("rmse_per_curve_deg", "generator")],
            "SEM all": s[("sem_per_curve_deg_all", "generator")],
            "mean-cycle SEM moving": s[("sem_per_curve_deg", "mean_cycle")],
            "duration R2": np.nan if d is None else d.loc["generator", "r2"]}


def _fit(obs, **params):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        gen = bm.BioMotionGenerator(**{"regression": "pls", **params}).fit(obs)
    reg = gen.regression_
    return {"PCs": gen.n_components_, "variance %": round(100 * gen.pca_.explained_variance_ratio_
                                                           .sum(), 2),
            "PLS per PC": ",".join(map(str, reg.n_pls_components_)),
            "gender PCs": ",".join(f"{j + 1}" for j in np.flatnonzero(reg.b_)) or "-"}


def choices(obs=None, label="simulated-lab") -> None:
    """Each choice against its alternative: the fit, then loo and loso headlines."""
    obs = obs if obs is not None else bm.load_observations("simulated-lab")[0]
    paper = bm.preset_params("paper")
    variants = {
        "paper preset (as published, our readings)": {},
        "gender: runner-level test (default)": {"gender_test": "runner"},
        "PLS inputs centred, not scaled": {"pls_scale": False},
        "Q^2 threshold 0 (any rise)": {"r2_threshold": 0.0},
        "Q^2 threshold 0.02": {"r2_threshold": 0.02},
        "null: observed column variances": {"pa_null": "variances"},
        "null: permutation": {"pa_null": "permutation", "pa_iterations": 200},
    }
    rows = []
    for name, change in variants.items():
        params = {**paper, **change}
        fast = {**params, "pa_iterations": 200} if params["pa_null"] != "identity" else params
        row = {"choice": name, **_fit(obs, **params)}
        for protocol in ("loo", "loso"):
            if protocol == "loo" and params["pa_null"] != "identity":
                row["loo SEM moving"] = np.nan  # minutes: one simulated null per fold
                continue
            v = _val(obs, protocol, **fast)
            row[f"{protocol} SEM moving"] = v["SEM moving"]
            row[f"{protocol} RMSE moving"] = v["RMSE moving"]
        rows.append(row)
        print(row, flush=True)
    print(f"\n{label}\n" + pd.DataFrame(rows).to_markdown(index=False, floatfmt=".3f"))
    _sixty_four(obs, paper)
    _eq7(obs)


def _sixty_four(obs, paper) -> None:
    """The paper's 64 variables: pelvis height + 21 segments x 3 (here: no toes, no
    horizontal pelvis translations) against our 72."""
    drop = [v for v in bm.VARIABLES if v in ("Pelvis.tx", "Pelvis.tz")
            or v.split(".")[0] in ("RightToe", "LeftToe")]
    observed = obs.observed.copy()
    W = obs.W.copy()
    for v in drop:
        j = bm.VARIABLES.index(v)
        observed[j] = False
        W[:, :, j] = 0.0
    sub = bm.Observations(W, obs.meta, observed)
    for label, o in (("72 variables", obs), ("64 variables", sub)):
        row = {"variables": label, **_fit(o, **paper)}
        for protocol in ("loo", "loso"):
            v = _val(o, protocol, **paper)
            row[f"{protocol} SEM moving"] = round(v["SEM moving"], 3)
        print(row)


def _eq7(obs) -> None:
    """The paper's eq. 7 as printed against ICC(2,1), per observation (loo, paper preset)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = bm.validate(obs, "loo", preset="paper")
    P = res.predictions["generator"]
    angles = ~np.isin(bm.VARIABLES, bm.TRANSLATION_VARIABLES) & obs.observed
    T = obs.W[:, :, angles].reshape(len(obs), -1)
    E = P[:, :, angles].reshape(len(obs), -1)
    eq7 = E.var(axis=1, ddof=1) / (T.var(axis=1, ddof=1) + E.var(axis=1, ddof=1))
    icc = res.per_observation.query("model == 'generator'")["icc"]
    curves = res.per_curve.query("model == 'generator' and kind == 'angle'")
    print(f"eq. 7 as printed, per observation: mean {eq7.mean():.3f} (sd {eq7.std(ddof=1):.3f}); "
          f"ICC(2,1): {icc.mean():.3f}; SEM per curve (SD over one curve's samples) "
          f"{curves['sem'].mean():.3f} vs RMSE {curves['rmse'].mean():.3f} deg (all angles)")


def stride() -> None:
    """Step 1's choice: the steady stride closest to the median stride (ours) or the one
    in the middle of the sequence (the paper, ``stride_choice="middle"``): steps 1-3 on
    the simulated lab's trials both ways, then the paper preset fitted and validated."""
    cohort = bm.load_cohort("simulated-lab")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ours, _ = bm.extract_observations(cohort)
        paper_way, _ = bm.extract_observations(cohort, stride_choice="middle")
    key = ["subject", "trial"]
    a = ours.meta[key].astype(str).agg("/".join, axis=1)
    b = paper_way.meta[key].astype(str).agg("/".join, axis=1)
    common = sorted(set(a) & set(b))
    ia = [int(np.flatnonzero(a == k)[0]) for k in common]
    ib = [int(np.flatnonzero(b == k)[0]) for k in common]
    angles = ~np.isin(bm.VARIABLES, bm.TRANSLATION_VARIABLES)
    diff = ours.W[ia][:, :, angles] - paper_way.W[ib][:, :, angles]
    rms = np.sqrt((diff**2).mean(axis=(1, 2)))
    print(f"observations kept: median-closest {len(ours)}, middle {len(paper_way)}; "
          f"same stride chosen in {int((rms < 1e-9).sum())} of {len(common)} trials; "
          f"RMS difference of the two strides (angles) median {np.median(rms):.2f}, "
          f"max {rms.max():.2f} deg")
    paper = bm.preset_params("paper")
    for label, obs in (("closest to the median (ours)", ours), ("middle (paper)", paper_way)):
        row = {"stride": label, **_fit(obs, **paper)}
        for protocol in ("loo", "loso"):
            v = _val(obs, protocol, **paper)
            row[f"{protocol} SEM moving"] = round(v["SEM moving"], 3)
            row[f"{protocol} RMSE moving"] = round(v["RMSE moving"], 3)
        print(row)


def headline() -> None:
    rows = []
    for name, obs in _cohorts():
        for preset in ("paper", "pls-runner"):
            for protocol in ("loo", "loso"):
                start = time.perf_counter()
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    res = bm.validate(obs, protocol, preset=preset)
                seconds = time.perf_counter() - start
                s = res.stats().set_index(["metric", "model"])["mean"]
                d = res.duration_stats().set_index("model")
                angles = res.per_curve.query("model == 'generator' and kind == 'angle'")
                n_flat = len(res.flat_variables)
                row = {"cohort": name, "preset": preset, "protocol": protocol,
                       "moving / flat": f"{angles.variable.nunique() - n_flat} / {n_flat}"}
                for model in ("generator", "mean_cycle", "least_squares"):
                    row[f"SEM {model}"] = s[("sem_per_curve_deg", model)]
                row["RMSE generator"] = s[("rmse_per_curve_deg", "generator")]
                row["RMSE mean cycle"] = s[("rmse_per_curve_deg", "mean_cycle")]
                for g in bm.JOINT_GROUPS:
                    row[f"RMSE {g}"] = s[(f"rmse_deg_{g}", "generator")]
                row["SEM flat"] = s[("sem_per_curve_deg_flat", "generator")]
                row["SEM all"] = s[("sem_per_curve_deg_all", "generator")]
                row["ICC obs"] = s[("icc_per_observation", "generator")]
                for model in ("generator", "speed_only"):
                    if model in d.index:
                        row[f"dur R2 {model}"] = d.loc[model, "r2"]
                        row[f"dur RMSE ms {model}"] = d.loc[model, "rmse_ms"]
                row["s"] = round(seconds, 1)
                rows.append(row)
                print(row, flush=True)
    print(pd.DataFrame(rows).to_markdown(index=False, floatfmt=".3f"))


if __name__ == "__main__":
    commands = {"pa": parallel_counts, "gender": gender, "choices": choices,
                "headline": headline, "stride": stride}
    what = sys.argv[1] if len(sys.argv) > 1 else "headline"
    if what not in commands or len(sys.argv) > 2:
        sys.exit(f"usage: python benchmarks/method_choices.py [{'|'.join(commands)}]; "
                 f"got {' '.join(sys.argv[1:])!r}\n{__doc__}")
    commands[what]()
