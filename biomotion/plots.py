"""Plotly figures of each step of the method, shared by the app and the notebooks.

This module imports plotly, so ``import biomotion`` does not import it: the
library runs without plotly, and ``biomotion.fig_*`` (or ``biomotion.plots``)
imports this module on first use.

Every builder takes plain arrays or biomotion containers and returns a
``plotly.graph_objects.Figure``; none of them fits anything.  Figures are built
from dicts (one validation pass when plotly wraps them) because the app rebuilds
some of them on every slider move.

3-D views map the canonical frame (``+X`` forward, ``+Y`` up, ``+Z`` right) to
plotly's z-up scene as ``(x, y, z) = (X, -Z, Y)``: forward, left, up, which
keeps the scene right-handed.
"""

from __future__ import annotations

import html
from collections.abc import Sequence
from functools import lru_cache

import numpy as np
import pandas as pd
import plotly.graph_objects as go

from .core._motion import Motion, Observations
from .core import _names
from .core._skeleton import SEGMENTS, Skeleton, variable_index

__all__ = [
    "fig_angle_curves",
    "fig_strides",
    "fig_explained_variance",
    "fig_parallel_analysis",
    "fig_r2_curves",
    "fig_histogram",
    "fig_skeleton_animation",
    "fig_cycle_with_spread",
    "fig_input_effects",
    "skeleton_points",
    "foot_contacts",
    "CAMERAS",
    "fig_crowd_animation",
    "PrebuiltFigure",
]

# The name table's look-ups read a DataFrame (~3 ms each); figures rebuilt on
# every slider move need them in microseconds.
variable_name = lru_cache(maxsize=None)(_names.variable_name)
variable_label = lru_cache(maxsize=None)(_names.variable_label)

_PALETTE = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b",
            "#e377c2", "#17becf", "#bcbd22", "#7f7f7f")
#: Fill of a band around the first curve of ``fig_cycle_with_spread`` (its colour, faint).
_BAND_FILL = "rgba(31,119,180,0.22)"
# Leaf segments whose end sites (head top, finger tips, toe tips) are drawn.
_LEAVES = ("Head", "RightHand", "LeftHand", "RightToe", "LeftToe")


class PrebuiltFigure(go.Figure):
    """A figure held as its plain plotly spec (dicts and numpy arrays) until it is changed.

    Building ``go.Figure`` objects validates and copies every array of every
    frame (about 0.2 s for a 50-frame skeleton), which the app would pay on
    each slider move.  This subclass skips that (and the default template, so
    Streamlit's theme or plotly.js defaults apply) for what only reads the
    spec: :meth:`to_dict` (which ``fig.show()``, ``to_html``, ``to_image`` and
    ``st.plotly_chart`` use).  Anything else a user does with it
    (``fig.update_layout(title=...)``, ``fig.layout``, ``fig.add_trace``, ...)
    first turns it into an ordinary, fully validated ``go.Figure``, so every
    plotly method works as documented.
    """

    # Public names that only read the spec, so need no plotly objects.
    _READS_SPEC = frozenset({"to_dict", "to_plotly_json", "to_json", "to_html", "to_image",
                             "write_html", "write_json", "write_image", "show",
                             "is_prebuilt"})

    def __init__(self, spec: dict):
        super().__init__()
        self._spec = spec

    def __getattribute__(self, name: str):
        if name[0] != "_" and name not in PrebuiltFigure._READS_SPEC:
            super().__getattribute__("_materialise")()
        return super().__getattribute__(name)

    def _materialise(self) -> None:
        spec = self.__dict__.get("_spec")
        if spec is not None:
            self.__dict__["_spec"] = None
            go.Figure.__init__(self, _fast_copy(spec))

    @property
    def is_prebuilt(self) -> bool:
        """Whether the figure is still a plain spec (nothing has changed it)."""
        return self.__dict__.get("_spec") is not None

    def to_dict(self) -> dict:
        spec = self.__dict__.get("_spec")
        return super().to_dict() if spec is None else _fast_copy(spec)

    def to_plotly_json(self) -> dict:
        return self.to_dict()


def _unit(variable: str) -> str:
    return "m" if variable.endswith((".tx", ".ty", ".tz")) else "deg"


def _unit_and_sign(variable: str) -> str:
    """``'deg, + = flexion'``: the part of the variable's label after its name."""
    return variable_label(variable)[len(variable_name(variable)) + 2:-1]


def _plain(text) -> str:
    """Text from data (names, file names) shown as written: plotly renders pseudo-HTML
    (``<a href>``, ``<b>``, ``<br>``) in names, hover text and titles, and decodes entities,
    so ``&``, ``<`` and ``>`` become entities."""
    return html.escape(str(text), quote=False)


def _file_name(source) -> str:
    return str(source).replace("\\", "/").rstrip("/").rsplit("/", 1)[-1]


def _phase(n_samples: int) -> np.ndarray:
    return 100.0 * np.arange(n_samples) / n_samples


def fig_angle_curves(obs: Observations, variable: str = "RightLowerLeg.z",
                     rows: Sequence[int] | None = None, color_by: str | None = "sex",
                     max_curves: int = 200) -> "PrebuiltFigure":
    """One motion variable against % of the stride for chosen observations (paper Fig. 1).

    Parameters
    ----------
    obs : Observations
        W of shape (n, N, 72).
    variable : str
        One of :data:`biomotion.VARIABLES`.
    rows : sequence of int, optional
        Observations to draw (default: all, at most ``max_curves``).
    color_by : str or None
        A categorical ``obs.meta`` column that picks the colour (e.g. ``"sex"``).
    max_curves : int
        Cap on the number of curves, so a large cohort stays responsive.
    """
    j = variable_index(variable)
    rows = list(range(obs.n_observations)) if rows is None else [int(r) for r in rows]
    rows = rows[:max_curves]
    x = _phase(obs.n_samples)
    x_closed = np.append(x, 100.0)
    groups = {}
    traces = []
    for r in rows:
        meta = obs.meta.iloc[r]
        group = str(meta[color_by]) if color_by and color_by in obs.meta.columns else ""
        colour = groups.setdefault(group, _PALETTE[len(groups) % len(_PALETTE)])
        y = obs.W[r, :, j]
        traces.append({
            "type": "scatter", "mode": "lines", "x": x_closed, "y": np.append(y, y[0]),
            "line": {"color": colour, "width": 1.2}, "opacity": 0.7,
            "name": _plain(group or f"{meta['subject']}/{meta['trial']}"),
            "legendgroup": group, "showlegend": bool(group) and group not in
            {t["legendgroup"] for t in traces},
            "hovertext": _plain(f"{meta['subject']} / {meta['trial']}"), "hoverinfo": "text+y",
        })
    layout = {
        "title": {"text": f"{variable_name(variable)}: {len(rows)} observation(s)"},
        "xaxis": {"title": {"text": "% of stride (right foot strike = 0)"}, "range": [0, 100]},
        "yaxis": {"title": {"text": variable_label(variable)}},
        "legend": {"title": {"text": color_by or ""}},
        "margin": {"t": 50, "r": 10},
    }
    # Up to max_curves traces: validating them would cost ~0.2 s per rerun.
    return PrebuiltFigure({"data": traces, "layout": layout})


def fig_strides(motion: Motion, strikes_s, candidates: pd.DataFrame | None = None,
                variable: str = "RightFoot.z", *, start_col: str = "start_s",
                end_col: str = "end_s", chosen_col: str = "chosen",
                left_strikes_s=None) -> go.Figure:
    """A raw trial with its foot strikes, candidate strides and the chosen one (step 1).

    Parameters
    ----------
    motion : Motion
        The trial, values shape (n_frames, 72).
    strikes_s : array-like
        Right foot-strike times (s).
    candidates : DataFrame, optional
        One row per candidate stride with start and end times (s) and a boolean
        ``chosen`` column; the chosen stride is shaded darker.
    variable : str
        The variable drawn against time.
    left_strikes_s : array-like, optional
        Left foot-strike times (s), drawn dashed.
    """
    j = variable_index(variable)
    t = motion.times
    y = motion.values[:, j]
    lo, hi = float(np.min(y)), float(np.max(y))
    shapes, traces = [], [{
        "type": "scatter", "mode": "lines", "x": t, "y": y, "name": variable_name(variable),
        "line": {"color": "#333", "width": 1.4},
    }]
    if candidates is not None and len(candidates):
        for _, row in candidates.iterrows():
            chosen = bool(row.get(chosen_col, False))
            shapes.append({
                "type": "rect", "xref": "x", "yref": "paper", "x0": float(row[start_col]),
                "x1": float(row[end_col]), "y0": 0, "y1": 1, "line": {"width": 0},
                "fillcolor": "#2ca02c" if chosen else "#1f77b4",
                "opacity": 0.35 if chosen else 0.08, "layer": "below",
            })
        traces.append({"type": "scatter", "mode": "markers", "x": [None], "y": [None],
                       "marker": {"color": "#2ca02c", "symbol": "square", "size": 12},
                       "name": "chosen stride"})
        traces.append({"type": "scatter", "mode": "markers", "x": [None], "y": [None],
                       "marker": {"color": "#1f77b4", "symbol": "square", "size": 12,
                                  "opacity": 0.3}, "name": "candidate strides"})
    for times, name, dash in ((strikes_s, "right foot strike", "solid"),
                              (left_strikes_s, "left foot strike", "dot")):
        if times is None:
            continue
        times = np.asarray(times, float)
        xs = np.repeat(times, 3)
        ys = np.tile([lo, hi, np.nan], len(times))
        xs[2::3] = np.nan
        traces.append({"type": "scatter", "mode": "lines", "x": xs, "y": ys, "name": name,
                       "line": {"color": "#d62728", "dash": dash, "width": 1}})
    layout = {
        # The file name only: a source is often a path on the server.
        "title": {"text": f"{_plain(_file_name(motion.source)) or 'trial'}: "
                          f"{variable_name(variable)} with foot strikes"},
        "xaxis": {"title": {"text": "time (s)"}},
        "yaxis": {"title": {"text": variable_label(variable)}},
        "shapes": shapes, "margin": {"t": 50, "r": 10},
    }
    return PrebuiltFigure({"data": traces, "layout": layout})


def fig_explained_variance(ratio, n_retained: int | None = None, max_components: int = 30
                           ) -> go.Figure:
    """Explained variance ratio per PC (bars) and cumulative (line).

    Parameters
    ----------
    ratio : array-like, shape (n_components,)
        Fraction of the total variance of W explained by each PC.
    n_retained : int, optional
        Number of PCs kept (marked by a vertical line).
    """
    ratio = np.asarray(ratio, float)[:max_components]
    k = np.arange(1, len(ratio) + 1)
    traces = [
        {"type": "bar", "x": k, "y": 100 * ratio, "name": "per PC",
         "marker": {"color": "#1f77b4"}},
        {"type": "scatter", "mode": "lines+markers", "x": k, "y": 100 * np.cumsum(ratio),
         "name": "cumulative", "line": {"color": "#d62728"}},
    ]
    shapes = []
    if n_retained:
        shapes.append({"type": "line", "xref": "x", "yref": "paper", "x0": n_retained + 0.5,
                       "x1": n_retained + 0.5, "y0": 0, "y1": 1,
                       "line": {"dash": "dash", "color": "#555"}})
    layout = {
        "title": {"text": "Explained variance" + (f" ({n_retained} PCs retained)"
                                                  if n_retained else "")},
        "xaxis": {"title": {"text": "principal component (number)"},
                  "dtick": 1 if len(k) <= 30 else None},
        "yaxis": {"title": {"text": "% of variance"}, "range": [0, 100]},
        "shapes": shapes, "margin": {"t": 50, "r": 10},
    }
    return PrebuiltFigure({"data": traces, "layout": layout})


def fig_parallel_analysis(observed, random, n_retained: int | None = None,
                          quantile: float | None = None, random_mean=None,
                          max_components: int = 30, ylabel: str = "eigenvalue") -> go.Figure:
    """Observed eigenvalues against those of random data (Horn; paper Fig. 2).

    Parameters
    ----------
    observed : array-like, shape (k,)
        Eigenvalues of the (standardised) data.
    random : array-like, shape (k,)
        The chosen quantile of eigenvalues of the random data sets.
    n_retained : int, optional
        Components whose observed eigenvalue exceeds the random one.
    random_mean : array-like, shape (k,), optional
        Mean random eigenvalues, drawn dotted.
    ylabel : str
        What the values are (``ParallelAnalysisResult`` with the covariance
        method holds explained-variance ratios).
    """
    observed = np.asarray(observed, float)[:max_components]
    random = np.asarray(random, float)[:max_components]
    k = np.arange(1, len(observed) + 1)
    kr = np.arange(1, len(random) + 1)
    qname = f"random, {100 * quantile:g}th percentile" if quantile else "random"
    traces = [
        {"type": "scatter", "mode": "lines+markers", "x": k, "y": observed, "name": "observed",
         "line": {"color": "#1f77b4"}},
        {"type": "scatter", "mode": "lines+markers", "x": kr, "y": random, "name": qname,
         "line": {"color": "#d62728", "dash": "dash"}},
    ]
    if random_mean is not None:
        traces.append({"type": "scatter", "mode": "lines", "x": kr,
                       "y": np.asarray(random_mean, float)[:max_components],
                       "name": "random, mean", "line": {"color": "#d62728", "dash": "dot"}})
    if n_retained:
        traces.append({"type": "scatter", "mode": "markers", "x": k[:n_retained],
                       "y": observed[:n_retained], "name": f"retained ({n_retained})",
                       "marker": {"color": "#2ca02c", "size": 11, "symbol": "circle-open",
                                  "line": {"width": 2}}})
    layout = {
        "title": {"text": f"Parallel analysis: {n_retained} component(s) retained"
                  if n_retained is not None else "Parallel analysis"},
        "xaxis": {"title": {"text": "principal component (number)"}},
        "yaxis": {"title": {"text": ylabel}, "type": "log"},
        "margin": {"t": 50, "r": 10},
    }
    return PrebuiltFigure({"data": traces, "layout": layout})


def fig_r2_curves(r2_curves, chosen=None, max_pcs: int = 12, start: int = 0) -> go.Figure:
    """Leave-one-out R^2 of each PC's PLS model against its number of components (Fig. 3).

    Parameters
    ----------
    r2_curves : array-like, shape (c, K + 1), or DataFrame
        ``r2_curves[i][m]`` is the leave-one-out R^2 of PC i+1 with
        ``start + m`` PLS components (``ScoreRegression.r2_curves_``: start 0,
        i.e. 0 components = predict the mean); a DataFrame is read with PCs in
        columns and components in rows.
    chosen : sequence of int, optional
        Number of PLS components chosen for each PC (marked by a star).
    start : int
        Components of the first column.
    """
    if isinstance(r2_curves, pd.DataFrame):
        curves = [r2_curves[c].dropna().to_numpy(float) for c in r2_curves.columns]
    else:
        curves = [np.asarray(c, float) for c in r2_curves]
    curves = curves[:max_pcs]
    traces = []
    for i, c in enumerate(curves):
        colour = _PALETTE[i % len(_PALETTE)]
        x = np.arange(start, start + len(c))
        traces.append({"type": "scatter", "mode": "lines+markers", "x": x, "y": c,
                       "name": f"PC{i + 1}", "line": {"color": colour}, "legendgroup": str(i)})
        if chosen is not None and i < len(chosen) and start <= int(chosen[i]) < start + len(c):
            n = int(chosen[i])
            traces.append({"type": "scatter", "mode": "markers", "x": [n], "y": [c[n - start]],
                           "marker": {"color": colour, "size": 14, "symbol": "star"},
                           "showlegend": False, "legendgroup": str(i),
                           "hovertext": f"PC{i + 1}: {n} component(s) chosen",
                           "hoverinfo": "text"})
    layout = {
        "title": {"text": "Leave-one-out R² per PC (stars: chosen PLS components)"},
        "xaxis": {"title": {"text": "PLS components (number)"}, "dtick": 1},
        "yaxis": {"title": {"text": "R² (leave one out, no unit)"}},
        "margin": {"t": 50, "r": 10},
    }
    return PrebuiltFigure({"data": traces, "layout": layout})


def fig_histogram(values, title: str = "", xlabel: str = "", bins: int = 20,
                  reference: dict | None = None) -> go.Figure:
    """Histogram with mean, 5th and 95th percentiles marked (paper Figs. 4 and 5).

    Parameters
    ----------
    values : array-like, shape (n,)
        E.g. ICC per observation or SEM per curve; NaNs are dropped.
    reference : dict, optional
        Published figures ``{"mean": ..., "p5": ..., "p95": ...}`` drawn dotted.
    """
    v = np.asarray(values, float)
    v = v[np.isfinite(v)]
    stats = {}
    if len(v):
        stats = {"mean": v.mean(), "p5": np.percentile(v, 5), "p95": np.percentile(v, 95)}
    sd = v.std(ddof=1) if len(v) > 1 else float("nan")
    traces = [{"type": "histogram", "x": v, "nbinsx": bins, "name": xlabel or "values",
               "marker": {"color": "#1f77b4"}, "opacity": 0.85}]
    shapes, annotations = [], []
    for source, dash, colour in ((stats, "solid", "#d62728"), (reference or {}, "dot", "#555")):
        for name in ("mean", "p5", "p95"):
            if name in source and np.isfinite(source[name]):
                x = float(source[name])
                shapes.append({"type": "line", "xref": "x", "yref": "paper", "x0": x, "x1": x,
                               "y0": 0, "y1": 1, "line": {"color": colour, "dash": dash}})
                if source is stats:
                    annotations.append({"x": x, "y": 1.02, "xref": "x", "yref": "paper",
                                        "text": name, "showarrow": False,
                                        "font": {"size": 10, "color": colour}})
    subtitle = (f"n={len(v)}, mean {stats['mean']:.3g}, sd {sd:.3g}, "
                f"5th {stats['p5']:.3g}, 95th {stats['p95']:.3g}" if stats else "no values")
    layout = {
        "title": {"text": f"{title}<br><sup>{subtitle}</sup>"},
        "xaxis": {"title": {"text": xlabel}}, "yaxis": {"title": {"text": "count (number)"}},
        "shapes": shapes, "annotations": annotations, "bargap": 0.05,
        "margin": {"t": 70, "r": 10}, "showlegend": False,
    }
    return PrebuiltFigure({"data": traces, "layout": layout})


def skeleton_points(values: np.ndarray | None, skeleton: Skeleton, *,
                    transforms: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """Joint centres plus leaf end sites, in plotly's scene axes.

    Parameters
    ----------
    values : ndarray, shape (n_frames, 72)
    skeleton : Skeleton
    transforms : tuple of ndarray, optional
        ``skeleton.global_transforms(values)``, when the caller has them already.

    Returns
    -------
    ndarray, shape (n_frames, 28, 3)
        The 23 joints then the end sites of :data:`_LEAVES`, as (forward, left, up).
    """
    rot, pos = transforms or skeleton.global_transforms(values)
    ends = [pos[:, SEGMENTS.index(s)] + rot[:, SEGMENTS.index(s)] @ skeleton.end_sites[s]
            for s in _LEAVES]
    pts = np.concatenate([pos, np.stack(ends, axis=1)], axis=1)
    return np.stack([pts[..., 0], -pts[..., 2], pts[..., 1]], axis=-1)


def _heels(skeleton: Skeleton, transforms: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    """The right and left heel points in plotly's scene axes, shape (n_frames, 2, 3): drawn
    so that a foot's sole, and so its contact with the floor, can be seen."""
    marks = skeleton.landmarks(transforms=transforms)
    heels = np.stack([marks["RightHeel"], marks["LeftHeel"]], axis=1)
    return np.stack([heels[..., 0], -heels[..., 2], heels[..., 1]], axis=-1)


def _chain_index() -> np.ndarray:
    # Three polylines cover every bone (legs through the pelvis, spine to the
    # head top, arms through T8), two more close each foot (ball, heel, ankle);
    # -1 marks a break (a NaN point).  Indices into skeleton_points' 28 points
    # followed by the two heels of _heels.
    n = len(SEGMENTS)
    end = {s: n + k for k, s in enumerate(_LEAVES)}
    heel = {"Right": n + len(_LEAVES), "Left": n + len(_LEAVES) + 1}
    seg = SEGMENTS.index
    legs = [end["RightToe"], seg("RightToe"), seg("RightFoot"), seg("RightLowerLeg"),
            seg("RightUpperLeg"), seg("Pelvis"), seg("LeftUpperLeg"), seg("LeftLowerLeg"),
            seg("LeftFoot"), seg("LeftToe"), end["LeftToe"]]
    spine = [seg(s) for s in ("Pelvis", "L5", "L3", "T12", "T8", "Neck", "Head")] + [end["Head"]]
    arms = [end["RightHand"], seg("RightHand"), seg("RightForeArm"), seg("RightUpperArm"),
            seg("RightShoulder"), seg("T8"), seg("LeftShoulder"), seg("LeftUpperArm"),
            seg("LeftForeArm"), seg("LeftHand"), end["LeftHand"]]
    feet = [[seg(f"{side}Toe"), heel[side], seg(f"{side}Foot")] for side in ("Right", "Left")]
    return np.array(legs + [-1] + spine + [-1] + arms + [-1] + feet[0] + [-1] + feet[1])


_CHAIN = _chain_index()


def _chains(pts: np.ndarray) -> np.ndarray:
    """Polyline points of the skeleton and its heels (``pts``: (..., 30, 3)), shape
    (..., 40, 3), NaN at the breaks."""
    out = pts[..., np.where(_CHAIN < 0, 0, _CHAIN), :].astype(np.float32)
    out[..., _CHAIN < 0, :] = np.nan
    return out


def _fast_copy(obj):
    # Copies the containers of a spec, not its (never mutated) numpy arrays and
    # strings: ~10x faster than copy.deepcopy on a 25-frame animation.
    if isinstance(obj, dict):
        return {k: _fast_copy(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_fast_copy(v) for v in obj]
    return obj


#: Camera presets of the 3-D runner (plotly scene coordinates: forward, left, up).
CAMERAS: dict[str, dict] = {
    "side": {"eye": {"x": 0.05, "y": -1.45, "z": 0.12}, "up": {"x": 0, "y": 0, "z": 1}},
    "front": {"eye": {"x": 1.45, "y": 0.0, "z": 0.12}, "up": {"x": 0, "y": 0, "z": 1}},
    "top": {"eye": {"x": 0.0, "y": -0.01, "z": 1.9}, "up": {"x": 1, "y": 0, "z": 0}},
    "3/4": {"eye": {"x": 0.95, "y": -1.1, "z": 0.35}, "up": {"x": 0, "y": 0, "z": 1}},
}
#: A foot is marked in contact where its lowest point is this close to the floor (m).
CONTACT_TOLERANCE_M = 0.01


def _point_lights(pts: np.ndarray) -> np.ndarray:
    """The classic point-light set (Johansson 1973): head, shoulders, elbows, wrists, hips,
    knees, ankles, plus the toe tips; shape (..., 15, 3) from skeleton_points' (..., 28, 3)."""
    seg = SEGMENTS.index
    head = (pts[..., seg("Head"), :] + pts[..., len(SEGMENTS) + _LEAVES.index("Head"), :]) / 2
    joints = [seg(f"{side}{part}") for part in ("UpperArm", "ForeArm", "Hand", "UpperLeg",
                                                "LowerLeg", "Foot") for side in ("Right", "Left")]
    toes = [len(SEGMENTS) + _LEAVES.index(t) for t in ("RightToe", "LeftToe")]
    return np.concatenate([head[..., None, :], pts[..., joints + toes, :]], axis=-2)


def foot_contacts(values: np.ndarray | None, skeleton: Skeleton,
                  tolerance_m: float = CONTACT_TOLERANCE_M, *,
                  transforms: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """Where each foot touches the floor, by forward kinematics.

    A foot is in contact when its lowest point (heel, toe joint or toe tip) is
    within ``tolerance_m`` of the floor (height 0, the rest pose's sole).

    Parameters
    ----------
    values : ndarray, shape (n_frames, 72)
    skeleton : Skeleton
    transforms : tuple of ndarray, optional
        ``skeleton.global_transforms(values)``, when the caller has them already.

    Returns
    -------
    ndarray, shape (n_frames, 2, 3)
        For the right then the left foot, the floor point under its lowest
        point in plotly's scene axes (forward, left, 0), NaN when not in contact.
    """
    rot, pos = transforms or skeleton.global_transforms(values)
    marks = skeleton.landmarks(transforms=(rot, pos))
    floor = skeleton.sole_height()
    out = np.full((len(pos), 2, 3), np.nan)
    for k, side in enumerate(("Right", "Left")):
        cand = np.stack([marks[f"{side}Heel"], pos[:, SEGMENTS.index(f"{side}Toe")],
                         marks[f"{side}ToeTip"]], axis=1)  # (n, 3 points, xyz)
        low = np.argmin(cand[..., 1], axis=1)
        lowest = cand[np.arange(len(cand)), low]
        touch = lowest[:, 1] - floor <= tolerance_m
        out[touch, k] = np.column_stack([lowest[touch, 0], -lowest[touch, 2],
                                         np.zeros(int(touch.sum()))])
    return out


def _floor_grid(x: list[float], y: list[float], step: float, colour: str) -> dict:
    """Grid lines on the floor (z = 0) every ``step`` metres, as one scatter3d trace."""
    xs, ys = [], []
    for gx in np.arange(np.ceil(x[0] / step) * step, x[1] + 1e-9, step):
        xs += [gx, gx, None]
        ys += [y[0], y[1], None]
    for gy in np.arange(np.ceil(y[0] / step) * step, y[1] + 1e-9, step):
        xs += [x[0], x[1], None]
        ys += [gy, gy, None]
    return {"type": "scatter3d", "mode": "lines", "x": xs, "y": ys, "z": [0 if v is not None
                                                                         else None for v in xs],
            "line": {"color": colour, "width": 1}, "hoverinfo": "skip"}


def fig_skeleton_animation(motions: Motion | Sequence[Motion], *, labels: Sequence[str] = (),
                           display: str = "skeleton", height_m: float | Sequence[float] = 1.75,
                           loops: int = 100, title: str = "", figure_height: int = 640,
                           min_frame_ms: float = 25.0, dot_size: float = 7.0,
                           camera: str = "side", contacts: bool = True, grid_m: float = 0.5
                           ) -> "PrebuiltFigure":
    """A 3-D runner (or several side by side) looping with play/pause and camera buttons.

    Each motion is drawn in its own 3-D scene, all on the same scale, as
    prebuilt plotly frames; the play button queues them ``loops`` times, so a
    periodic cycle runs on at its real speed (frame duration = the motion's
    frame time, times the frame step).  Frames closer than ``min_frame_ms``
    are thinned (a browser redraws a 3-D scene at about 40 fps at best, so
    denser frames would slow the runner down).  3-D traces cannot be tweened,
    so frames use ``redraw: true``: plotly ignores ``redraw: false`` for
    scatter3d and the runner would not move.

    Parameters
    ----------
    motions : Motion or sequence of Motion
        Values shape (n_frames, 72); several motions must share ``frame_time``
        (the first one's is used).
    labels : sequence of str
        Text shown above each runner.
    display : {"skeleton", "points"}
        Bones and joints, or a point-light display (15 white dots on black:
        head, shoulders, elbows, wrists, hips, knees, ankles, toe tips).
    height_m : float or sequence of float
        Body height scaling each motion's skeleton when it has none of its own.
    loops : int
        How many times the play button runs the motion.
    dot_size : float
        Marker size (px) of the point lights (the skeleton's joints are drawn
        at half of it).
    camera : {"side", "front", "top", "3/4"}
        The starting view (:data:`CAMERAS`); buttons switch between them.
    contacts : bool
        Mark a foot in contact with the floor (:func:`foot_contacts`) with an
        orange (right) or green (left) footprint.
    grid_m : float
        Spacing of the floor grid (m).

    Returns
    -------
    PrebuiltFigure
        Floor plane and grid (z = 0), turntable cameras the user can drag,
        and the cameras kept across app reruns (``uirevision``).
    """
    if display not in ("skeleton", "points"):
        raise ValueError(f"display={display!r}; expected 'skeleton' or 'points'")
    if camera not in CAMERAS:
        raise ValueError(f"camera={camera!r}; expected one of {sorted(CAMERAS)}")
    motions = [motions] if isinstance(motions, Motion) else list(motions)
    if not motions:
        raise ValueError("no motion to animate; give at least one Motion")
    heights = ([height_m] * len(motions) if np.ndim(height_m) == 0 else list(height_m))
    frame_ms = 1000.0 * motions[0].frame_time
    step = max(1, int(np.ceil(min_frame_ms / frame_ms - 1e-9)))
    keep = np.arange(0, min(m.n_frames for m in motions), step)
    pts, feet = _runner_points(motions, heights, keep, contacts)
    dark = display == "points"
    shapes = _point_lights(pts).astype(np.float32) if dark else _chains(pts)
    n_dynamic = len(motions)
    statics, scenes, annotations = _runner_scenes(pts, labels, dark, camera, grid_m)
    # Frames update only the moving traces (runners, then contacts); floors stay.
    moving = list(range(n_dynamic * (2 if contacts else 1)))
    frames = [{"name": str(f), "data": _runner_traces(shapes[:, f], feet, f, dark, dot_size),
               "traces": moving} for f in range(len(keep))]
    layout = {
        "title": {"text": title}, **scenes, "showlegend": False, "annotations": annotations,
        "height": figure_height, "margin": {"l": 0, "r": 0, "t": 40 if title else 10, "b": 0},
        # Keeps the user's camera when the app sends a new runner.
        "uirevision": "runner",
        "paper_bgcolor": "black" if dark else "white",
        "font": {"color": "white" if dark else "#222"},
        "updatemenus": _runner_menus(len(keep), frame_ms * step, loops, n_dynamic, dark),
    }
    data = _runner_traces(shapes[:, 0], feet, 0, dark, dot_size) + statics
    return PrebuiltFigure({"data": data, "layout": layout, "frames": frames})


def _runner_points(motions: list[Motion], heights: list, keep: np.ndarray, contacts: bool
                   ) -> tuple[np.ndarray, list]:
    """Scene points of each motion's kept frames, shape (n_motions, n_kept, 30, 3) (23
    joints, 5 end sites, 2 heels), and each motion's :func:`foot_contacts` (None without)."""
    pts, feet = [], []
    for m, h in zip(motions, heights):
        skel = m.skeleton if m.skeleton is not None else Skeleton.from_height(float(h))
        transforms = skel.global_transforms(m.values[keep])
        pts.append(np.concatenate([skeleton_points(None, skel, transforms=transforms),
                                   _heels(skel, transforms)], axis=1))
        feet.append(foot_contacts(None, skel, transforms=transforms) if contacts else None)
    return np.stack(pts), feet


def _runner_traces(shapes: np.ndarray, feet: list, f: int, dark: bool, dot_size: float
                   ) -> list[dict]:
    """The moving traces of frame ``f``: each runner (``shapes``: (n_motions, n_points, 3)),
    then each runner's footprints when ``feet`` has them."""
    traces = []
    for k, p in enumerate(shapes):
        trace = {"type": "scatter3d", "x": p[:, 0], "y": p[:, 1], "z": p[:, 2],
                 "scene": _scene(k), "hoverinfo": "skip"}
        if dark:
            trace.update(mode="markers", marker={"size": dot_size, "color": "white"})
        else:
            trace.update(mode="lines+markers",
                         marker={"size": max(2.0, dot_size / 2), "color": "#1f3b73"},
                         line={"color": _PALETTE[k % len(_PALETTE)], "width": 7})
        traces.append(trace)
    for k, contact in enumerate(feet):
        if contact is None:
            continue
        c = contact[f].astype(np.float32)
        traces.append({"type": "scatter3d", "mode": "markers", "x": c[:, 0],
                       "y": c[:, 1], "z": c[:, 2], "scene": _scene(k),
                       "marker": {"size": 9, "color": ["#ff7f0e", "#2ca02c"],
                                  "symbol": "circle", "opacity": 0.9},
                       "hoverinfo": "skip"})
    return traces


def _runner_scenes(pts: np.ndarray, labels: Sequence[str], dark: bool, camera: str,
                   grid_m: float) -> tuple[list[dict], dict, list[dict]]:
    """Each runner's 3-D scene: (floor and grid traces, scene layouts by name, labels).

    One scale for every scene: the largest runner's extent, centred on each; the
    box fits the body closely so that the runner fills the view.
    """
    lo = pts.min(axis=(1, 2))
    hi = pts.max(axis=(1, 2))
    half = max(float(np.max((hi - lo)[:, :2])) / 2 + 0.15, 0.8)
    top = float(hi[:, 2].max()) + 0.08
    statics, scenes, annotations = [], {}, []
    grid_colour = "#555" if dark else "#b0b0b0"
    width = 1.0 / len(pts)
    for k in range(len(pts)):
        centre = (lo[k] + hi[k]) / 2
        rng = [[float(centre[i] - half), float(centre[i] + half)] for i in range(2)]
        rng.append([0.0, top])
        gx, gy = rng[0], rng[1]
        statics.append({"type": "mesh3d", "x": [gx[0], gx[1], gx[1], gx[0]],
                        "y": [gy[0], gy[0], gy[1], gy[1]], "z": [0, 0, 0, 0], "i": [0, 0],
                        "j": [1, 2], "k": [2, 3], "color": "#333" if dark else "#e4e4e4",
                        "opacity": 0.6, "hoverinfo": "skip", "showscale": False,
                        "scene": _scene(k)})
        statics.append({**_floor_grid(gx, gy, grid_m, grid_colour), "scene": _scene(k)})
        axis = {"showbackground": False, "showticklabels": False, "title": {"text": ""},
                "showgrid": False, "zeroline": False, "showspikes": False}
        scenes[_scene(k)] = {
            "xaxis": {**axis, "range": rng[0]}, "yaxis": {**axis, "range": rng[1]},
            "zaxis": {**axis, "range": rng[2]}, "aspectmode": "manual",
            "aspectratio": {"x": 2 * half / top, "y": 2 * half / top, "z": 1.0},
            "camera": _fast_copy(CAMERAS[camera]), "dragmode": "turntable",
            "bgcolor": "black" if dark else "white",
            "domain": {"x": _domain(k * width, (k + 1) * width), "y": [0, 1]}}
        if k < len(labels):
            annotations.append({"text": str(labels[k]), "x": (k + 0.5) * width, "y": 0.99,
                                "xref": "paper", "yref": "paper", "showarrow": False,
                                "yanchor": "top", "font": {"size": 15}})
    return statics, scenes, annotations


def _runner_menus(n_frames: int, duration_ms: float, loops: int, n_scenes: int, dark: bool
                  ) -> list[dict]:
    """Play/pause buttons (the ``n_frames`` frames queued ``loops`` times, each shown
    ``duration_ms``) and one camera button per :data:`CAMERAS` preset for every scene."""
    play = {"label": "▶ play", "method": "animate",
            "args": [[str(f) for f in range(n_frames)] * int(loops),
                     {"frame": {"duration": duration_ms, "redraw": True}, "mode": "immediate",
                      "transition": {"duration": 0}, "fromcurrent": False}]}
    pause = {"label": "❚❚ pause", "method": "animate",
             "args": [[None], {"frame": {"duration": 0, "redraw": False}, "mode": "immediate",
                               "transition": {"duration": 0}}]}
    views = [{"label": name, "method": "relayout",
              "args": [{f"{_scene(k)}.camera": _fast_copy(cam)
                        for k in range(n_scenes)}]} for name, cam in CAMERAS.items()]
    button_style = {"type": "buttons", "showactive": False, "direction": "left",
                    "yanchor": "bottom", "y": 0.0, "pad": {"l": 4, "b": 4},
                    "bgcolor": "#444" if dark else "#f0f0f0",
                    "font": {"color": "white" if dark else "#222"}}
    return [{**button_style, "x": 0.0, "xanchor": "left", "buttons": [play, pause]},
            {**button_style, "x": 1.0, "xanchor": "right", "buttons": views}]


def fig_crowd_animation(motions: Sequence[Motion], *, display: str = "points",
                        dot_size: float = 5.0, columns: int = 5,
                        spacing_m: tuple[float, float] = (1.6, 1.1), loops: int = 100,
                        title: str = "", figure_height: int = 640,
                        min_frame_ms: float = 25.0, camera: str = "3/4",
                        grid_m: float = 0.5) -> "PrebuiltFigure":
    """A crowd of runners in one 3-D scene, in rows of ``columns``, looping together.

    Like :func:`fig_skeleton_animation` for up to a few dozen runners: one
    scene (a browser has a handful of 3-D contexts, not twenty), runner ``k``
    placed ``spacing_m`` (forward, lateral) apart on a grid; the motions share
    their frame count and frame time (the first one's is used), so each should
    hold whole cycles over the same duration to loop seamlessly.

    Parameters
    ----------
    motions : sequence of Motion
        Values shape (n_frames, 72), each running in place (its progression
        taken out).
    display : {"points", "skeleton"}
        Point lights (15 white dots on black per runner) or bones and joints.
    columns : int
        Runners per row.
    spacing_m : (float, float)
        Forward and lateral distance between neighbours (m).
    """
    if display not in ("skeleton", "points"):
        raise ValueError(f"display={display!r}; expected 'skeleton' or 'points'")
    if camera not in CAMERAS:
        raise ValueError(f"camera={camera!r}; expected one of {sorted(CAMERAS)}")
    motions = list(motions)
    if not motions:
        raise ValueError("no motion to animate; give at least one Motion")
    frame_ms = 1000.0 * motions[0].frame_time
    step = max(1, int(np.ceil(min_frame_ms / frame_ms - 1e-9)))
    keep = np.arange(0, min(m.n_frames for m in motions), step)
    pts = []
    for k, m in enumerate(motions):
        skel = m.skeleton if m.skeleton is not None else Skeleton.from_height(1.75)
        transforms = skel.global_transforms(m.values[keep])
        p = np.concatenate([skeleton_points(None, skel, transforms=transforms),
                            _heels(skel, transforms)], axis=1)
        row, col = divmod(k, int(columns))
        p[..., 0] += col * spacing_m[0] - p[..., 0].mean()  # each centred on its place
        p[..., 1] -= row * spacing_m[1]
        pts.append(p)
    pts = np.stack(pts)
    dark = display == "points"
    shapes = _point_lights(pts).astype(np.float32) if dark else _chains(pts)

    def frame_trace(f: int) -> dict:
        p = shapes[:, f].reshape(-1, 3) if dark else np.concatenate(
            [np.vstack([s, [[np.nan] * 3]]) for s in shapes[:, f]])
        trace = {"type": "scatter3d", "x": p[:, 0], "y": p[:, 1], "z": p[:, 2],
                 "scene": "scene", "hoverinfo": "skip"}
        if dark:
            trace.update(mode="markers", marker={"size": dot_size, "color": "white"})
        else:
            trace.update(mode="lines+markers",
                         marker={"size": max(2.0, dot_size / 2), "color": "#1f3b73"},
                         line={"color": _PALETTE[0], "width": 5})
        return trace

    lo = pts.reshape(-1, 3).min(axis=0) - 0.3
    hi = pts.reshape(-1, 3).max(axis=0) + 0.3
    top = float(hi[2]) + 0.05
    gx, gy = [float(lo[0]), float(hi[0])], [float(lo[1]), float(hi[1])]
    statics = [{"type": "mesh3d", "x": [gx[0], gx[1], gx[1], gx[0]],
                "y": [gy[0], gy[0], gy[1], gy[1]], "z": [0, 0, 0, 0], "i": [0, 0], "j": [1, 2],
                "k": [2, 3], "color": "#333" if dark else "#e4e4e4", "opacity": 0.6,
                "hoverinfo": "skip", "showscale": False, "scene": "scene"},
               {**_floor_grid(gx, gy, grid_m, "#555" if dark else "#b0b0b0"), "scene": "scene"}]
    axis = {"showbackground": False, "showticklabels": False, "title": {"text": ""},
            "showgrid": False, "zeroline": False, "showspikes": False}
    extent = max(gx[1] - gx[0], gy[1] - gy[0], top)
    scene = {"xaxis": {**axis, "range": gx}, "yaxis": {**axis, "range": gy},
             "zaxis": {**axis, "range": [0.0, top]}, "aspectmode": "manual",
             "aspectratio": {"x": (gx[1] - gx[0]) / extent, "y": (gy[1] - gy[0]) / extent,
                             "z": top / extent},
             "camera": _fast_copy(CAMERAS[camera]), "dragmode": "turntable",
             "bgcolor": "black" if dark else "white"}
    frames = [{"name": str(f), "data": [frame_trace(f)], "traces": [0]}
              for f in range(len(keep))]
    layout = {"title": {"text": title}, "scene": scene, "showlegend": False,
              "height": figure_height,
              "margin": {"l": 0, "r": 0, "t": 40 if title else 10, "b": 0},
              "uirevision": "crowd", "paper_bgcolor": "black" if dark else "white",
              "font": {"color": "white" if dark else "#222"},
              "updatemenus": _runner_menus(len(keep), frame_ms * step, loops, 1, dark)}
    return PrebuiltFigure({"data": [frame_trace(0)] + statics, "layout": layout,
                           "frames": frames})


def _scene(k: int) -> str:
    """Name of the k-th 3-D scene (a trace's ``scene`` and its layout key): scene, scene2..."""
    return "scene" + ("" if k == 0 else str(k + 1))


def _domain(lo: float, hi: float) -> list[float]:
    # Rounding noise (e.g. -5.6e-17) would fall outside plotly's [0, 1].
    return [float(np.clip(round(lo, 6), 0, 1)), float(np.clip(round(hi, 6), 0, 1))]


def fig_cycle_with_spread(values: np.ndarray, variables: Sequence[str],
                          mean: np.ndarray | None = None, sd: np.ndarray | None = None,
                          k_sd: float = 1.0, name: str = "generated",
                          others: dict | None = None, n_cols: int = 2,
                          band: tuple[np.ndarray, np.ndarray] | None = None,
                          band_name: str = "prediction band") -> go.Figure:
    """Joint curves of one cycle over the cohort's mean +- k SD band, one panel per variable.

    Parameters
    ----------
    values : ndarray, shape (N, 72)
        The cycle (e.g. ``Cycle.values``).
    variables : sequence of str
        Variables to draw, one panel each.
    mean, sd : ndarray, shape (N', 72), optional
        The cohort's mean and SD per sample (N' may differ from N).
    others : dict of str to ndarray (N, 72), optional
        More curves to draw (e.g. the measured cycle beside the predicted one).
    band : (lower, upper), each ndarray (N, 72), optional
        A band around the cycle (e.g. ``(Cycle.lower, Cycle.upper)``, the
        prediction band), shaded in the cycle's colour; named ``band_name``
        in the legend.

    Returns
    -------
    PrebuiltFigure
        Rebuilt on every slider move, so kept as a plain spec.
    """
    variables = list(variables)
    if not variables:
        raise ValueError("no variable to draw; choose at least one of biomotion.VARIABLES")
    n_cols = max(1, min(n_cols, len(variables)))
    n_rows = int(np.ceil(len(variables) / n_cols))
    gap_x, gap_y = 0.08, min(0.12, 0.5 / n_rows)
    width = (1 - gap_x * (n_cols - 1)) / n_cols
    height = (1 - gap_y * (n_rows - 1)) / n_rows
    series = {name: np.asarray(values, float)}
    series.update({k: np.asarray(v, float) for k, v in (others or {}).items()})
    traces, layout, annotations = [], {}, []
    for i, v in enumerate(variables):
        j = variable_index(v)
        row, col = divmod(i, n_cols)
        x0 = col * (width + gap_x)
        y1 = 1 - row * (height + gap_y)
        suffix = "" if i == 0 else str(i + 1)
        layout[f"xaxis{suffix}"] = {"domain": _domain(x0, x0 + width),
                                    "anchor": f"y{suffix}", "range": [0, 100]}
        if row == n_rows - 1 or i + n_cols >= len(variables):
            layout[f"xaxis{suffix}"]["title"] = {"text": "% of stride"}
        layout[f"yaxis{suffix}"] = {"domain": _domain(y1 - height, y1), "anchor": f"x{suffix}",
                                    "title": {"text": _unit_and_sign(v)}}
        annotations.append({"text": variable_name(v), "x": x0 + width / 2, "y": y1,
                            "xref": "paper", "yref": "paper", "xanchor": "center",
                            "yanchor": "bottom", "showarrow": False, "font": {"size": 13}})
        axes = {"xaxis": f"x{suffix}", "yaxis": f"y{suffix}"}
        if mean is not None and sd is not None:
            x = np.append(_phase(len(mean)), 100.0)
            m = np.append(mean[:, j], mean[0, j])
            s = np.append(sd[:, j], sd[0, j])
            traces.append({"type": "scatter", "x": np.concatenate([x, x[::-1]]),
                           "y": np.concatenate([m + k_sd * s, (m - k_sd * s)[::-1]]),
                           "fill": "toself", "fillcolor": "rgba(120,120,120,0.25)",
                           "line": {"width": 0}, "hoverinfo": "skip",
                           "name": f"cohort mean ± {k_sd:g} SD", "legendgroup": "band",
                           "showlegend": i == 0, **axes})
            traces.append({"type": "scatter", "mode": "lines", "x": x, "y": m,
                           "line": {"color": "#777", "dash": "dot", "width": 1},
                           "name": "cohort mean", "legendgroup": "mean", "showlegend": i == 0,
                           **axes})
        if band is not None:
            lo, hi = (np.asarray(b, float)[:, j] for b in band)
            x = np.append(_phase(len(lo)), 100.0)
            traces.append({"type": "scatter", "x": np.concatenate([x, x[::-1]]),
                           "y": np.concatenate([np.append(hi, hi[0]),
                                                np.append(lo, lo[0])[::-1]]),
                           "fill": "toself", "fillcolor": _BAND_FILL, "line": {"width": 0},
                           "hoverinfo": "skip", "name": band_name,
                           "legendgroup": "prediction band", "showlegend": i == 0, **axes})
        for k, (label, arr) in enumerate(series.items()):
            x = np.append(_phase(len(arr)), 100.0)
            traces.append({"type": "scatter", "mode": "lines", "x": x,
                           "y": np.append(arr[:, j], arr[0, j]), "name": _plain(label),
                           "line": {"color": _PALETTE[k % len(_PALETTE)], "width": 2},
                           "legendgroup": label, "showlegend": i == 0, **axes})
    layout.update({"height": 260 * n_rows + 60, "margin": {"t": 40, "r": 10},
                   "legend": {"orientation": "h", "y": -0.12}, "annotations": annotations})
    return PrebuiltFigure({"data": traces, "layout": layout})


def fig_input_effects(effects: dict, variable: str, title: str = "") -> "PrebuiltFigure":
    """How much a change of each input moves one variable's curve, across the stride.

    Parameters
    ----------
    effects : dict of str to ndarray, shape (N,)
        Label of the input change (e.g. ``"+10 cm of height"``) to the change
        of the variable at each of the N samples (its unit).
    variable : str
        One of :data:`biomotion.VARIABLES` (names the y axis).
    """
    traces = []
    for k, (label, y) in enumerate(effects.items()):
        y = np.asarray(y, float)
        x = np.append(_phase(len(y)), 100.0)
        traces.append({"type": "scatter", "mode": "lines", "x": x, "y": np.append(y, y[0]),
                       "name": label, "line": {"color": _PALETTE[k % len(_PALETTE)],
                                               "width": 2}})
    layout = {
        "title": {"text": title or f"Change of {variable_name(variable).lower()}"},
        "xaxis": {"title": {"text": "% of stride (right foot strike = 0)"}, "range": [0, 100]},
        "yaxis": {"title": {"text": f"change ({_unit(variable)})"}, "zeroline": True},
        "shapes": [{"type": "line", "xref": "paper", "x0": 0, "x1": 1, "yref": "y", "y0": 0,
                    "y1": 0, "line": {"color": "#999", "width": 1}}],
        "legend": {"orientation": "h", "y": -0.2}, "margin": {"t": 50, "r": 10},
    }
    return PrebuiltFigure({"data": traces, "layout": layout})
