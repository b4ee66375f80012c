"""Model subcommands: ``biomotion fit``, ``generate`` and ``validate``."""

from __future__ import annotations

import contextlib
import sys
from pathlib import Path

from ..core._errors import DataError
from ..core._motion import Observations
from ._args import (UsageError, add_progress, body, body_range, bounded, check_outputs, fraction,
                    progress)
from ._data import add_cohort_options, add_stride_option

__all__: list[str] = []


def register(subparsers) -> None:
    """Add ``fit``, ``generate`` and ``validate`` to the CLI parser."""
    fit = subparsers.add_parser(
        "fit", help="fit the generator to a cohort (default: the mixed model; --preset paper "
        "for the paper's method)",
        description="Fit the bio-motion generator to a cohort CSV (or to an observations "
        "table written by 'biomotion cycles', or a bundled cohort name) and save it. The "
        "default preset 'mixed' predicts runners it never saw better than the paper's method "
        "and indistinguishably from the strongest simple baselines (docs/validation.md, with "
        "the intervals); '--preset paper' is the paper's method exactly.")
    fit.add_argument("cohort", metavar="COHORT.csv")
    fit.add_argument("-o", "--output", required=True, metavar="MODEL", type=Path,
                     help="where to save the fitted generator")
    _pool_option(fit, "fit on COHORT and this cohort together (the mixed model only; the "
                      "model's frame is COHORT's)")
    add_stride_option(fit)
    _model_options(fit)
    fit.set_defaults(func=_fit)

    gen = subparsers.add_parser(
        "generate", help="synthesise running from age, sex, height, weight and speed",
        description="Synthesise a running motion with a fitted generator and write it as "
        "BVH (looped cycles) or CSV (one N x 72 cycle).")
    gen.add_argument("--model", required=True, metavar="MODEL", type=Path)
    gen.add_argument("--age", type=body("age"),
                     help="years (needed when the model has an age factor)")
    gen.add_argument("--sex", help="M or F (needed when the model has a gender factor)")
    gen.add_argument("--height", type=body("height_m"), required=True, help="metres")
    mass = gen.add_mutually_exclusive_group(required=True)
    mass.add_argument("--weight", type=body("weight_kg"), help="kg")
    mass.add_argument("--bmi", type=body("bmi"), help="kg/m^2 (instead of --weight)")
    gen.add_argument("--speed", type=body_range("speed_m_s", ordered=False), required=True,
                     help="m/s; FROM:TO (e.g. 3:4.5) writes a runner who changes speed, "
                     "--cycles cycles from FROM to TO in one BVH")
    gen.add_argument("--cycles", type=bounded("cycles"), default=4,
                     help="looped cycles, or the cycles of a speed ramp (default 4)")
    gen.add_argument("--sample", type=bounded("seed"), metavar="SEED",
                     help="a sampled individual instead of the average runner: a plausible "
                     "new runner with their own style, the same person for the same SEED "
                     "(docs/model.md)")
    gen.add_argument("--individual", type=bounded("seed"), default=0, metavar="I",
                     help="with --sample: which individual of that seed (default 0; 'biomotion "
                     "crowd' lists each runner's)")
    gen.add_argument("--fps", type=bounded("fps", integer=False), default=120.0,
                     help="frame rate (default 120)")
    gen.add_argument("--format", choices=("bvh", "csv"),
                     help="output format (default: from the file name, else bvh); a CSV "
                     "holds the prediction band's edges too when the model has one")
    gen.add_argument("--cohort", metavar="NAME",
                     help="a pooled model's cohort whose frame (joint-angle levels) to use "
                     "(default: the first cohort fitted)")
    gen.add_argument("-o", "--output", required=True, metavar="FILE", type=Path)
    gen.set_defaults(func=_generate)

    val = subparsers.add_parser(
        "validate", help="leave-one-runner-out / leave-one-out / external validation of "
        "every model beside the baselines",
        description="Refit the generator without each held-out runner (loso, the default "
        "and headline) or observation (loo), or fit on COHORT and test on --holdout; score "
        "the generator (--preset), every other preset (--compare) and the baselines (the mean "
        "cycle; least squares on speed, with its square, also on symmetrised strides; the "
        "nearest speeds; a ridge on every input; the unpenalised fit on every input) on the "
        "same folds: RMSE first, per joint group, each comparison with a bootstrap interval "
        "over runners, and the prediction bands' coverage.")
    val.add_argument("cohort", metavar="COHORT.csv",
                     help="cohort CSV, observations table, or a bundled cohort name")
    val.add_argument("--protocol", choices=("loso", "loo"), default="loso",
                     help="loso: leave one runner out (default); loo: one observation, the "
                     "paper's protocol")
    val.add_argument("--compare", nargs="*", metavar="PRESET",
                     help="presets scored beside the generator (default: every other preset; "
                     "give none to score the generator alone)")
    _pool_option(val, "also score the mixed model fitted on each training fold plus this "
                      "cohort (the held-out runners stay COHORT's)")
    val.add_argument("--holdout", metavar="OTHER.csv",
                     help="external validation: fit on COHORT, evaluate on this cohort "
                     "(--protocol is then ignored)")
    val.add_argument("--json", action="store_true",
                     help="print machine-readable results (with the baselines) instead")
    add_stride_option(val)
    _model_options(val)
    val.set_defaults(func=_validate)


def _pool_option(parser, text: str) -> None:
    parser.add_argument("--pool-with", action="append", default=[], metavar="OTHER",
                        help=f"{text}: a cohort CSV, observations table or bundled name "
                        "(repeatable)")


def _model_options(parser) -> None:
    from ..model._presets import DEFAULT_PRESET, PRESETS

    parser.add_argument("--preset", choices=sorted(PRESETS), default=DEFAULT_PRESET,
                        help="named set of the model's statistical choices: 'mixed' (the "
                             "default; docs/validation.md compares it with the baselines), "
                             "'paper' is the paper's method exactly (docs/model.md); the "
                             f"options below override it (default: {DEFAULT_PRESET})")
    parser.add_argument("--pa-iterations", type=bounded("pa_iterations"),
                        help="parallel-analysis iterations (default: the preset's, 1000)")
    parser.add_argument("--alpha", type=fraction,
                        help="significance level of the gender model (default 0.05)")
    parser.add_argument("--seed", type=bounded("seed"), help="random seed (default 0)")
    parser.add_argument("--pls-cv", choices=("loo", "subject"),
                        help="choose each PC's PLS components by leave-one-observation-out "
                             "R^2 (the paper, default) or leave-one-subject-out R^2")
    parser.add_argument("--select-inputs", action="store_true", default=None,
                        help="also choose per PC which inputs enter its PLS model "
                             "(beyond the paper; docs/model.md)")
    add_cohort_options(parser)
    add_progress(parser)


def _generator_params(args) -> dict:
    from ..model._presets import preset_params

    given = {"pa_iterations": args.pa_iterations, "alpha": args.alpha,
             "random_state": args.seed, "pls_cv": args.pls_cv,
             "select_inputs": args.select_inputs}
    return {**preset_params(args.preset), **{k: v for k, v in given.items() if v is not None}}


def _skipped(report, label: str) -> None:
    counts = report.counts()
    if counts["rejected"] or counts["failed"]:
        bad = report.table[report.table["status"] != "kept"]
        shown = "; ".join(f"{r.subject} {r.trial}: {r.status}" for r in bad.head(5).itertuples())
        more = f"; and {len(bad) - 5} more" if len(bad) > 5 else ""
        print(f"biomotion: {label}: {counts['kept']} of {len(report.table)} trials kept, "
              f"{counts['rejected']} rejected (range of motion) and {counts['failed']} failed "
              f"({shown}{more}); 'biomotion cycles' writes the report with the reasons",
              file=sys.stderr)


def read_observations(path, args=None) -> Observations:
    """Observations from an observations table, a cohort CSV or a bundled cohort's name.

    A file with ``variable@sample`` columns is the output of ``biomotion
    cycles`` and is read as it is; any other file is a cohort table whose
    trials are loaded and reduced to normalised strides (steps 1-3).  A name
    of :data:`biomotion.COHORT_NAMES` that is not a file (e.g. ``hamner2013``)
    loads that cohort's observations (cached).  ``args`` are the command's
    options: ``--stride`` (how step 1 picks each trial's stride; for a bundled
    name other than the default ``"median"`` the steps run again, uncached),
    ``--length-unit``, ``--confine`` and ``--progress``.  Trials that were
    rejected or failed are counted on stderr.
    """
    from ..core._csv import read_table
    from ..datasets._registry import COHORT_NAMES, load_cohort, load_observations
    from ..steps._pipeline import extract_observations
    from ._data import read_cohort_args

    stride_choice = getattr(args, "stride", "median")
    show = progress(args, f"{path}: trial") if args is not None else None
    path = Path(path)
    if not path.is_file() and str(path) in COHORT_NAMES:
        if stride_choice == "median":
            obs, report = load_observations(str(path))
        else:
            obs, report = extract_observations(load_cohort(str(path)),
                                               stride_choice=stride_choice, progress=show)
        _skipped(report, str(path))
        return obs
    if not path.is_file():
        raise DataError("file not found; expected a cohort CSV, an observations table or "
                        f"a bundled cohort name ({', '.join(COHORT_NAMES)})", path)
    table, lines = read_table(path, what="table")
    if any("@" in str(c) for c in table.columns):
        return Observations.from_frame(table, source=str(path), lines=lines)
    obs, report = extract_observations(read_cohort_args(path, args),
                                       stride_choice=stride_choice, progress=show)
    _skipped(report, str(path))
    return obs


@contextlib.contextmanager
def _about(source, doing: str):
    """Name the input in an error the model raises about its data (too few observations...)."""
    try:
        yield
    except DataError:
        raise
    except ValueError as exc:
        raise DataError(f"cannot {doing}: {exc}", str(source)) from None


def _fit(args) -> int:
    from ..model._generator import BioMotionGenerator
    from ..model._persistence import save_generator

    inputs = [("the cohort table", Path(args.cohort)),  # with its trials (check_outputs)
              *[(f"the --pool-with table {p}", Path(p)) for p in args.pool_with]]
    check_outputs([("-o", args.output)], inputs)
    params = _generator_params(args)
    from ..model._regressions import step5_class

    step5 = step5_class(params)
    if args.pool_with and not step5.pools:  # before any data is read
        raise UsageError("--pool-with needs the mixed model (--preset mixed, the default): "
                         "the paper's PLS cannot honour each cohort's variables")
    obs = read_observations(args.cohort, args)
    data = _pooled(args, obs)
    show = progress(args, "fit")
    if show is not None:
        print(f"fitting: PCA, parallel analysis ({params.get('pa_iterations', 1000)} "
              f"iterations), step 5 ({step5.label}) on {len(data.meta)} observations...",
              file=sys.stderr, flush=True)
    with _about(args.cohort, "fit the generator to this cohort"):
        gen = BioMotionGenerator(**params).fit(data)
    save_generator(gen, args.output)
    print(gen.summary())
    print(f"\nsaved {args.output} ({len(data.meta)} observations, "
          f"{data.meta['subject'].nunique()} subjects)")
    return 0


def _others(args, obs) -> dict:
    """The --pool-with cohorts by name (same N as the main cohort)."""
    others = {}
    for path in args.pool_with:
        other = read_observations(path, args)
        if other.n_samples != obs.n_samples:
            raise UsageError(f"--pool-with {path}: {other.n_samples} samples per stride, but "
                             f"{args.cohort} has {obs.n_samples}; expected the same N")
        name = _cohort_name(path)
        if name in others or name == _cohort_name(args.cohort):
            raise UsageError(f"--pool-with {path}: the cohort name {name!r} is given twice")
        others[name] = other
    return others


def _cohort_name(path) -> str:
    return Path(path).stem if Path(path).is_file() else str(path)


def _pooled(args, obs):
    """The cohort, or it pooled with the --pool-with cohorts (the mixed model only)."""
    from ..model._pooling import pool_cohorts

    if not args.pool_with:
        return obs
    return pool_cohorts({_cohort_name(args.cohort): obs, **_others(args, obs)})


def _sex(value: str) -> str:
    from ..core._design import SEX_SPELLINGS

    sex = SEX_SPELLINGS.get(str(value).strip().lower())
    if sex is None:
        raise UsageError(f"--sex {value!r}; expected M or F (also male/female, man/woman, "
                         "any case)")
    return sex


def _generate(args) -> int:
    import warnings

    import numpy as np

    from ..core._limits import MAX_FRAMES, MAX_STRIDE_S, MIN_STRIDE_S
    from ..core._skeleton import N_VARIABLES, VARIABLES
    from ..model._persistence import load_generator
    from ..model._style import Style

    sex = None if args.sex is None else _sex(args.sex)
    fmt = args.format or ("csv" if str(args.output).lower().endswith(".csv") else "bvh")
    ramp = isinstance(args.speed, tuple)
    if ramp and fmt == "csv":
        raise UsageError(f"--speed {args.speed[0]:g}:{args.speed[1]:g} writes a runner who "
                         "changes speed, a motion: give a .bvh output (a CSV holds one cycle: "
                         "give one --speed)")
    if args.sample is None and args.individual:
        raise UsageError(f"--individual {args.individual} needs --sample SEED")
    style = None if args.sample is None else Style(args.sample, args.individual)
    check_outputs([("-o", args.output)], [("the --model file", args.model)])
    gen = load_generator(args.model)
    if args.cohort is not None and args.cohort not in gen.cohorts_:
        raise UsageError(f"--cohort {args.cohort!r}; the model was fitted on "
                         f"{', '.join(repr(c) for c in gen.cohorts_ if c) or 'one cohort'}")
    for flag, value, factor, what in (("--age", args.age, "age", "years"),
                                      ("--sex", sex, "gender", "M or F")):
        if value is None and factor in gen.factors_:
            raise ValueError(f"{flag} is missing; this model uses the {factor} factor: give "
                             f"{flag} ({what})")
    speeds = np.linspace(*args.speed, args.cycles) if ramp else [args.speed]
    cycles = [gen.cycle(age=args.age, sex=sex, height_m=args.height, speed_m_s=float(speed),
                        weight_kg=args.weight, bmi=args.bmi, cohort=args.cohort, style=style)
              for speed in speeds]
    for cycle in cycles:
        stride = cycle.stride_duration_s
        if not MIN_STRIDE_S <= stride <= MAX_STRIDE_S:
            raise DataError(f"the model predicts a stride of {stride:.3g} s for these inputs "
                            f"(speed {cycle.inputs['speed_m_s']:g} m/s); expected "
                            f"{MIN_STRIDE_S:g}-{MAX_STRIDE_S:g} s (are the inputs far outside "
                            "the model's training range?)", args.model)
    cycle = cycles[0]
    stride = cycle.stride_duration_s
    who = "" if style is None else f" a sampled individual ({style}),"
    if fmt == "csv":
        cycle.to_csv(args.output)
        band = ("" if cycle.band is None else
                f", with its {100 * cycle.band_level:g} % prediction bands "
                "(_pointwise_lower/upper and _wholecurve_lower/upper columns)")
        print(f"wrote {args.output}:{who} one cycle, {cycle.values.shape[0]} samples x "
              f"{cycle.values.shape[1]} variables, stride {stride:.3f} s{band}")
        return 0
    frames = (int(round(sum(c.stride_duration_s for c in cycles) * args.fps)) if ramp
              else cycle.n_frames(args.cycles, args.fps))  # the count the file holds
    if frames > MAX_FRAMES:
        raise UsageError(f"--cycles {args.cycles} at --fps {args.fps:g} makes {frames} frames "
                         f"(stride {stride:.3f} s); at most {MAX_FRAMES} (docs/security.md): "
                         "write fewer cycles or a lower frame rate")
    n_obs = int(gen.observed_.sum())
    if n_obs < N_VARIABLES:
        moving = [v for v, o in zip(VARIABLES, gen.observed_) if o]
        warnings.warn(f"the model's cohort measured {n_obs} of the {N_VARIABLES} variables "
                      f"({', '.join(moving[:4])}{', ...' if n_obs > 4 else ''}): the other "
                      f"{N_VARIABLES - n_obs} BVH channels hold the rest pose (the root still "
                      "moves forward at --speed)")
    if ramp:
        from ..io._bvh import write_bvh
        from ..model._ramp import stitch_cycles

        write_bvh(stitch_cycles(cycles, fps=args.fps), args.output)
        print(f"wrote {args.output}:{who} {args.cycles} cycles from {args.speed[0]:g} to "
              f"{args.speed[1]:g} m/s at {args.fps:g} fps, stride "
              f"{cycles[0].stride_duration_s:.3f} to {cycles[-1].stride_duration_s:.3f} s")
        return 0
    cycle.to_bvh(args.output, n_cycles=args.cycles, fps=args.fps)
    print(f"wrote {args.output}:{who} {args.cycles} cycles at {args.fps:g} fps, "
          f"stride {stride:.3f} s")
    return 0


def _validate(args) -> int:
    from ..evaluation._validation import validate

    if args.progress is None and args.json:
        args.progress = False  # machine-readable output: no progress unless asked
    from ..model._presets import PRESETS, preset_params
    from ..model._regressions import step5_class

    # the arguments first: a typo is reported before steps 1-3 run on any trial
    compare = list(PRESETS) if args.compare is None else list(dict.fromkeys(args.compare))
    unknown = [p for p in compare if p not in PRESETS]
    if unknown:
        raise UsageError(f"--compare {' '.join(unknown)}: unknown preset(s); expected among "
                         f"{', '.join(sorted(PRESETS))}")
    compare = [p for p in compare if p != args.preset]
    params = _generator_params(args)
    if args.pool_with and not any(step5_class(p).pools
                                  for p in (params, *map(preset_params, compare))):
        raise UsageError("--pool-with needs the mixed model (--preset mixed, the default, or "
                         "--compare mixed)")
    obs = read_observations(args.cohort, args)
    holdout = read_observations(args.holdout, args) if args.holdout else None
    if holdout is not None and holdout.n_samples != obs.n_samples:
        raise UsageError(f"--holdout {args.holdout}: {holdout.n_samples} samples per stride, "
                         f"but {args.cohort} has {obs.n_samples}; expected the same N (rerun "
                         "'biomotion cycles --samples')")
    others = _others(args, obs)
    with _about(args.cohort, "validate on this cohort"):
        results = validate(obs, args.protocol, holdout=holdout, generator_params=params,
                           preset=args.preset, compare=tuple(compare), pool_with=others,
                           progress=progress(args, "fold"))
    print(results.to_json() if args.json else results.summary())
    return 0
