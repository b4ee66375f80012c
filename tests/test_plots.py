"""Figure builders of biomotion.plots: content checked against the input data."""

import base64
import subprocess
import sys

import numpy as np
import pandas as pd
import plotly.graph_objects as go
import pytest
from numpy.testing import assert_allclose

import biomotion as bm
from biomotion import plots

N = 50


@pytest.fixture
def obs(rng):
    n = 6
    phase = np.arange(N) / N
    W = np.zeros((n, N, 72))
    for i in range(n):
        W[i, :, bm.variable_index("RightLowerLeg.z")] = -40 - 10 * i + 30 * np.cos(2 * np.pi * phase)
        W[i, :, bm.variable_index("RightUpperLeg.z")] = 25 * np.sin(2 * np.pi * phase) + i
    W += rng.normal(0, 0.1, W.shape)
    meta = pd.DataFrame({"subject": [f"S{i // 2}" for i in range(n)],
                         "trial": [f"T{i % 2}" for i in range(n)],
                         "sex": ["M", "F"] * 3, "age": 30.0, "height_m": 1.75,
                         "weight_kg": 70.0, "speed_m_s": 3.0, "stride_duration_s": 0.7})
    return bm.Observations(W, meta)


@pytest.fixture
def motion(obs):
    return bm.Motion(obs.W[0], 0.7 / N)


def validated(fig) -> go.Figure:
    """A fully validated plotly figure (raises on any invalid property)."""
    return go.Figure(fig.to_dict())


def arr(values) -> np.ndarray:
    """Trace data as floats, also when plotly holds it as a base64 typed array."""
    if isinstance(values, dict) and "bdata" in values:
        out = np.frombuffer(base64.b64decode(values["bdata"]), dtype=values["dtype"])
        return out.astype(float).reshape(values.get("shape", out.shape))
    return np.array([np.nan if v is None else v for v in values], dtype=float)


def test_angle_curves_draw_each_chosen_observation(obs):
    W_before = obs.W.copy()
    fig = validated(bm.fig_angle_curves(obs, "RightLowerLeg.z", rows=[1, 3]))
    assert len(fig.data) == 2
    j = bm.variable_index("RightLowerLeg.z")
    assert_allclose(arr(fig.data[1].y)[:-1], obs.W[3, :, j], atol=1e-12)
    assert arr(fig.data[1].y)[-1] == pytest.approx(obs.W[3, 0, j])  # closed at 100 %
    assert arr(fig.data[0].x)[-1] == 100.0
    assert_allclose(obs.W, W_before, atol=0)


def test_angle_curves_reject_unknown_variable(obs):
    with pytest.raises(KeyError, match="unknown motion variable"):
        bm.fig_angle_curves(obs, "Knee.flexion")


def test_strides_marks_chosen_and_candidate_strides(motion):
    cand = pd.DataFrame({"start_s": [0.0, 0.2], "end_s": [0.2, 0.34], "chosen": [False, True]})
    fig = validated(bm.fig_strides(motion, [0.0, 0.2], cand, "RightLowerLeg.z",
                                   left_strikes_s=[0.1]))
    rects = fig.layout.shapes
    assert len(rects) == 2
    chosen = [r for r in rects if r.fillcolor == "#2ca02c"]
    assert len(chosen) == 1 and chosen[0].x0 == 0.2 and chosen[0].x1 == 0.34
    strikes = [t for t in fig.data if t.name == "right foot strike"][0]
    assert_allclose(arr(strikes.x)[::3], [0.0, 0.2])


def test_explained_variance_cumulative(obs):
    ratio = np.array([0.5, 0.3, 0.1])
    fig = validated(bm.fig_explained_variance(ratio, n_retained=2))
    assert_allclose(arr(fig.data[1].y), [50, 80, 90])
    assert fig.layout.shapes[0].x0 == 2.5


def test_parallel_analysis_marks_retained():
    fig = validated(bm.fig_parallel_analysis([5, 3, 1, 0.5], [2, 1.5, 1.2, 1.0], n_retained=2,
                                             quantile=0.95, random_mean=[1.5, 1.2, 1, .9]))
    retained = [t for t in fig.data if str(t.name).startswith("retained")][0]
    assert list(arr(retained.x)) == [1, 2]
    assert "95th percentile" in fig.data[1].name


def test_r2_curves_star_at_chosen_component():
    curves = np.array([[0.0, 0.4, 0.5, 0.45], [0.0, 0.1, 0.05, 0.0]])
    fig = validated(bm.fig_r2_curves(curves, chosen=[2, 1]))
    stars = [t for t in fig.data if t.marker.symbol == "star"]
    assert [(arr(s.x)[0], arr(s.y)[0]) for s in stars] == [(2, 0.5), (1, 0.1)]
    assert list(arr(fig.data[0].x)) == [0, 1, 2, 3]  # r2_curves_ start at 0 components


def test_histogram_lines_at_mean_and_percentiles(rng):
    v = rng.normal(0.9, 0.04, 200)
    fig = validated(bm.fig_histogram(v, "ICC", "ICC", reference={"mean": 0.91}))
    xs = sorted(s.x0 for s in fig.layout.shapes if s.line.dash == "solid")
    assert_allclose(xs, sorted([v.mean(), np.percentile(v, 5), np.percentile(v, 95)]))
    assert any(s.x0 == 0.91 for s in fig.layout.shapes if s.line.dash == "dot")


@pytest.mark.parametrize("display", ["skeleton", "points"])
def test_skeleton_animation_frames_follow_the_motion(motion, display):
    fig = bm.fig_skeleton_animation(motion, display=display, height_m=1.75, min_frame_ms=25)
    spec = validated(fig)
    step = int(np.ceil(25 / (1000 * motion.frame_time)))
    assert len(spec.frames) == len(range(0, N, step))
    play = spec.layout.updatemenus[0].buttons[0]
    assert play.args[1]["frame"]["duration"] == pytest.approx(1000 * motion.frame_time * step)
    assert play.args[1]["frame"]["redraw"] is True  # scatter3d cannot skip the redraw
    # Frame k shows motion frame k * step: the right hip and knee, mapped (X, -Z, Y).
    skel = bm.Skeleton.from_height(1.75)
    joints = skel.forward_kinematics(motion.values[[2 * step]])[0]
    trace = spec.frames[2].data[0]
    pts = np.column_stack([arr(trace.x), arr(trace.y), arr(trace.z)])
    for segment in ("RightUpperLeg", "RightLowerLeg"):
        p = joints[bm.SEGMENTS.index(segment)]
        expected = np.array([p[0], -p[2], p[1]])
        assert np.nanmin(np.linalg.norm(pts - expected, axis=1)) < 1e-5
    ground = [t for t in spec.data if t.type == "mesh3d"][0]
    assert set(arr(ground.z)) == {0}
    grid = [t for t in spec.data if t.type == "scatter3d" and t.mode == "lines"
            and t.hoverinfo == "skip" and set(arr(t.z)[np.isfinite(arr(t.z))]) == {0}]
    assert grid, "expected a floor grid"
    mode = spec.frames[0].data[0].mode
    assert mode == ("markers" if display == "points" else "lines+markers")
    if display == "points":  # the classic point-light set: 13 joints and the toe tips
        assert len(arr(trace.x)) == 15 and spec.frames[0].data[0].marker.size == 7
    # Camera presets: a relayout button per view, for the scene.
    views = spec.layout.updatemenus[1].buttons
    assert [b.label for b in views] == list(bm.CAMERAS)
    assert views[0].args[0]["scene.camera"] == bm.CAMERAS["side"]


def test_foot_contacts_mark_a_foot_on_the_floor():
    skel = bm.Skeleton.from_height(1.75)
    values = np.zeros((3, 72))
    values[1, bm.variable_index("Pelvis.ty")] = 0.005  # still within 1 cm
    values[2, bm.variable_index("Pelvis.ty")] = 0.05   # both feet in the air
    contacts = bm.foot_contacts(values, skel)
    assert contacts.shape == (3, 2, 3)
    assert np.isfinite(contacts[:2]).all() and np.isnan(contacts[2]).all()
    assert_allclose(contacts[:2, :, 2], 0)
    # Right foot on the runner's right: plotly's y is -Z, so negative.
    assert contacts[0, 0, 1] < 0 < contacts[0, 1, 1]
    fig = validated(bm.fig_skeleton_animation(bm.Motion(values, 0.05), min_frame_ms=1))
    feet = [f.data[1] for f in fig.frames]
    assert [np.isfinite(arr(t.x)).sum() for t in feet] == [2, 2, 0]
    # The drawn skeleton includes the heels, so a planted foot is seen on the floor: in the
    # rest pose the lowest drawn point is the sole (0); lifted 5 cm, it is 5 cm up.
    lowest = [np.nanmin(arr(f.data[0].z)) for f in fig.frames]
    assert_allclose(lowest, [skel.sole_height(), 0.005 + skel.sole_height(),
                             0.05 + skel.sole_height()], atol=1e-6)
    heel = skel.landmarks(values[:1])["RightHeel"][0]
    drawn = np.column_stack([arr(getattr(fig.frames[0].data[0], c)) for c in "xyz"])
    assert np.isclose(drawn, [heel[0], -heel[2], heel[1]], atol=1e-6).all(axis=1).any()


def test_dot_size_and_unknown_camera(motion):
    fig = validated(bm.fig_skeleton_animation(motion, display="points", dot_size=3))
    assert fig.frames[0].data[0].marker.size == 3
    with pytest.raises(ValueError, match="expected one of"):
        bm.fig_skeleton_animation(motion, camera="below")


def test_update_layout_works_on_prebuilt_figures(obs, motion):
    """Issue 16: a title set with update_layout used to vanish silently."""
    for fig in (bm.fig_angle_curves(obs), bm.fig_skeleton_animation(motion),
                bm.fig_cycle_with_spread(obs.W[0], ["RightLowerLeg.z"])):
        assert fig.is_prebuilt
        fig.to_html(include_plotlyjs=False)
        assert fig.is_prebuilt  # reading the spec keeps it cheap
        fig.update_layout(title="My own title", xaxis_title="phase (%)")
        assert fig.to_dict()["layout"]["title"]["text"] == "My own title"
        assert "My own title" in fig.to_html(include_plotlyjs=False)
    fig = bm.fig_angle_curves(obs)
    fig.layout.title.text = "set directly"
    fig.add_hline(y=0)
    assert fig.to_dict()["layout"]["title"]["text"] == "set directly"
    assert len(fig.to_dict()["layout"]["shapes"]) == 1


def test_go_figure_of_a_library_figure_keeps_everything(obs, motion):
    """go.Figure(fig), as a student wraps a figure to restyle it, copies the data, the
    layout and the frames (a prebuilt spec must not give an empty figure)."""
    for fig in (bm.fig_angle_curves(obs), bm.fig_skeleton_animation(motion),
                bm.fig_cycle_with_spread(obs.W[0], ["RightLowerLeg.z", "Pelvis.ty"])):
        spec = fig.to_dict()
        copy = go.Figure(fig)
        assert len(copy.data) == len(spec["data"]) > 0
        assert len(copy.frames) == len(spec.get("frames", ()))
        assert copy.layout.title.text == spec["layout"].get("title", {}).get("text")
        assert copy.layout.yaxis.title.text == spec["layout"].get("yaxis", {}).get(
            "title", {}).get("text")
        copy.update_layout(title="restyled")
        assert fig.to_dict()["layout"].get("title", {}).get("text") != "restyled"  # a copy
    copy = go.Figure(bm.fig_angle_curves(obs, "RightLowerLeg.z"))
    assert copy.layout.yaxis.title.text == bm.variable_label("RightLowerLeg.z")


def test_axes_carry_anatomical_names_and_units(obs, motion):
    fig = validated(bm.fig_angle_curves(obs, "RightLowerLeg.z"))
    assert fig.layout.yaxis.title.text == bm.variable_label("RightLowerLeg.z")
    assert "deg" in fig.layout.yaxis.title.text and "flexion" in fig.layout.yaxis.title.text
    fig = validated(bm.fig_cycle_with_spread(obs.W[0], ["RightLowerLeg.z", "Pelvis.ty"]))
    assert fig.layout.annotations[0].text == bm.variable_name("RightLowerLeg.z")
    assert (f"{fig.layout.annotations[0].text} ({fig.layout.yaxis.title.text})"
            == bm.variable_label("RightLowerLeg.z"))
    assert fig.layout.yaxis2.title.text == "m, + = up"
    trial = bm.Motion(motion.values, motion.frame_time,
                      source="/home/someone/.cache/biomotion/S01/S01_T1.bvh")
    fig = validated(bm.fig_strides(trial, [0.1], None, "RightFoot.z"))
    assert fig.layout.title.text.startswith("S01_T1.bvh: Right ankle")
    assert "/home" not in fig.layout.title.text


def test_skeleton_animation_side_by_side_and_errors(motion):
    fig = validated(bm.fig_skeleton_animation([motion, motion], labels=["a", "b"]))
    a, b = fig.frames[0].data[:2]
    # Same pose, each runner in its own scene, on the same scale.
    assert (a.scene, b.scene) == ("scene", "scene2")
    assert_allclose(arr(a.y), arr(b.y), atol=1e-6)
    assert fig.layout.scene.xaxis.range == fig.layout.scene2.xaxis.range
    assert fig.layout.scene.domain.x[1] <= fig.layout.scene2.domain.x[0] + 1e-9
    assert [a.text for a in fig.layout.annotations] == ["a", "b"]
    with pytest.raises(ValueError, match="expected 'skeleton' or 'points'"):
        bm.fig_skeleton_animation(motion, display="stick")
    with pytest.raises(ValueError, match="at least one Motion"):
        bm.fig_skeleton_animation([])


def test_prebuilt_figure_is_not_mutated_by_to_dict(motion):
    fig = bm.fig_skeleton_animation(motion)
    d = fig.to_dict()
    d["layout"]["height"] = 1
    d["frames"].clear()
    assert fig.to_dict()["layout"]["height"] == 640 and fig.to_dict()["frames"]
    assert "<div" in fig.to_html(include_plotlyjs=False)


def test_cycle_with_spread_band(obs):
    mean, sd = obs.W.mean(axis=0), obs.W.std(axis=0, ddof=1)
    variables = ["RightLowerLeg.z", "RightUpperLeg.z", "Pelvis.ty"]
    fig = validated(bm.fig_cycle_with_spread(obs.W[0], variables, mean, sd, k_sd=2))
    j = bm.variable_index("RightUpperLeg.z")
    band = [t for t in fig.data if t.fill == "toself" and t.xaxis == "x2"][0]
    assert_allclose(arr(band.y)[:N], mean[:, j] + 2 * sd[:, j])
    line = [t for t in fig.data if t.name == "generated" and t.xaxis == "x2"][0]
    assert_allclose(arr(line.y)[:N], obs.W[0, :, j])
    assert len(fig.layout.annotations) == 3
    with pytest.raises(ValueError, match="choose at least one"):
        bm.fig_cycle_with_spread(obs.W[0], [])


def test_cycle_with_spread_draws_a_prediction_band(obs):
    """Issue 11: the band (lower, upper) shaded around the cycle, named in the legend once."""
    values = obs.W[0]
    lower, upper = values - 2.0, values + np.linspace(1, 3, N)[:, None]
    variables = ["RightLowerLeg.z", "Pelvis.ty"]
    fig = validated(bm.fig_cycle_with_spread(values, variables, band=(lower, upper),
                                             band_name="90 % band"))
    bands = [t for t in fig.data if t.name == "90 % band"]
    assert [t.xaxis for t in bands] == ["x", "x2"]
    assert [t.showlegend for t in bands] == [True, False]
    j = bm.variable_index("Pelvis.ty")
    y = arr(bands[1].y)
    assert_allclose(y[:N], upper[:, j])  # the upper edge forward, then the lower edge back
    assert_allclose(y[N + 1:][::-1][:N], lower[:, j])
    assert not [t for t in validated(bm.fig_cycle_with_spread(values, variables)).data
                if t.fill == "toself"]


def test_public_names_exported():
    assert plots.__all__ and set(plots.__all__) <= set(bm.__all__)
    for name in plots.__all__:
        assert getattr(bm, name) is getattr(plots, name)
    assert set(plots.__all__) <= set(dir(bm))
    assert set(bm.__all__) - set(plots.__all__) == {
        name for module in (bm.core, bm.io, bm.steps, bm.model, bm.evaluation, bm.datasets)
        for name in module.__all__}


# The library without the app's stack: plotly and streamlit are made unimportable in a
# fresh interpreter (None in sys.modules), then a model is fitted and a BVH written.
WITHOUT_PLOTLY = """
import sys
sys.modules["plotly"] = None
sys.modules["streamlit"] = None
import biomotion as bm
obs, _ = bm.load_observations("simulated-lab")
gen = bm.BioMotionGenerator(pa_iterations=50).fit(obs)
cycle = gen.cycle(age=30, sex="F", height_m=1.68, weight_kg=60, speed_m_s=3.5)
cycle.to_bvh(sys.argv[1], n_cycles=2, fps=120)
print(bm.read_bvh(sys.argv[1]).n_frames)
try:
    bm.fig_strides
except ImportError as exc:
    print("figures:", exc)
"""


def test_library_works_without_plotly_and_streamlit(tmp_path):
    """``import biomotion``, a fit and a BVH need neither plotly nor streamlit (the app's
    stack, kept in requirements.txt for the app); a figure then says what is missing."""
    bvh = tmp_path / "run.bvh"
    proc = subprocess.run([sys.executable, "-c", WITHOUT_PLOTLY, str(bvh)], capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    frames, message = proc.stdout.strip().splitlines()[-2:]
    assert int(frames) > 100 and bvh.read_text().startswith("HIERARCHY")
    assert "biomotion.fig_strides draws with plotly" in message
    assert "pip install plotly" in message


def test_import_biomotion_leaves_plotly_and_streamlit_unimported():
    code = ("import sys, biomotion; print('plotly' in sys.modules, 'streamlit' in sys.modules); "
            "biomotion.fig_strides; print('plotly' in sys.modules)")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120, check=True)
    assert proc.stdout.split() == ["False", "False", "True"]
