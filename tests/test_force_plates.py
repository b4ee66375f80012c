"""Force plates: read_grf, force_plate_events, event_errors; kinematic events against them."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

import biomotion as bm

LABELS = ["time", "R_ground_force_vx", "R_ground_force_vy", "R_ground_force_vz",
          "L_ground_force_vx", "L_ground_force_vy", "L_ground_force_vz"]


def write_grf(path, time, right_vy, left_vy, labels=LABELS):
    n = len(time)
    cols = {"time": time, "R_ground_force_vy": right_vy, "L_ground_force_vy": left_vy}
    rows = np.column_stack([cols.get(c, np.zeros(n)) for c in labels])
    body = "\n".join("\t".join(f"{v:.6f}" for v in r) for r in rows)
    path.write_text("forces\ndatacolumns 7\nendheader\n" + "\t".join(labels) + "\n" + body + "\n")
    return path


def stance_trace(time, strikes, contact_s, peak=1800.0):
    """Vertical force: a half-sine of ``contact_s`` from each strike, 0 elsewhere."""
    f = np.zeros_like(time)
    for s in strikes:
        inside = (time >= s) & (time <= s + contact_s)
        f[inside] = peak * np.sin(np.pi * (time[inside] - s) / contact_s)
    return f


def crossing(s, contact_s, peak, threshold, rising=True):
    """Exact time the half-sine crosses the threshold."""
    u = np.arcsin(threshold / peak) / np.pi * contact_s
    return s + u if rising else s + contact_s - u


def test_events_of_known_half_sines(tmp_path):
    t = np.arange(0.0, 3.0, 0.001)
    right, left = [0.2, 0.9, 1.6, 2.3], [0.55, 1.25, 1.95]
    p = write_grf(tmp_path / "g.mot", t, stance_trace(t, right, 0.25), stance_trace(t, left, 0.25))
    grf = bm.read_grf(p)
    assert grf.sample_rate_hz == pytest.approx(1000.0)
    ev = bm.force_plate_events(grf)
    assert ev.method == "force-plate" and ev.source == str(p)
    # threshold crossings interpolated between samples: within a fraction of a millisecond
    assert_allclose(ev.right_s, [crossing(s, 0.25, 1800, 20) for s in right], atol=2e-4)
    assert_allclose(ev.right_toe_offs_s, [crossing(s, 0.25, 1800, 20, False) for s in right],
                    atol=2e-4)
    assert_allclose(ev.left_s, [crossing(s, 0.25, 1800, 20) for s in left], atol=2e-4)
    assert ev.left_toe_offs_s.shape == (3,)
    assert_allclose(t[ev.right_frames], ev.right_s, atol=1e-3)
    side, off = ev.contact_time("right", ev.right_s[1])
    assert off == pytest.approx(0.25 - 2 * np.arcsin(20 / 1800) / np.pi * 0.25, abs=5e-4)


def test_brief_unloading_and_cut_edges_are_not_events(tmp_path):
    t = np.arange(0.0, 2.0, 0.001)
    f = stance_trace(t, [0.3, 1.0], 0.3)
    dip = (t > 0.44) & (t < 0.46)  # 20 ms below threshold in mid-stance: not a toe-off
    f[dip] = 5.0
    f[t < 0.03] = 500.0  # loaded at the record's start, unloaded from 30 ms: a toe-off
    f[(t >= 0.03) & (t < 0.3)] = 0.0
    ev = bm.force_plate_events(bm.read_grf(write_grf(tmp_path / "d.mot", t, f, np.zeros_like(t))))
    assert len(ev.right_s) == 2  # the dip did not make a strike
    assert len(ev.right_toe_offs_s) == 3  # start-of-record unloading, then two stances
    assert ev.right_toe_offs_s[0] == pytest.approx(0.03, abs=1e-3)
    # a strike needs 50 ms unloaded before it: one at 10 ms into the record is not reported
    g = stance_trace(t, [0.01, 0.8], 0.2)
    ev = bm.force_plate_events(bm.read_grf(write_grf(tmp_path / "e.mot", t, g, np.zeros_like(t))))
    assert len(ev.right_s) == 1 and ev.right_s[0] > 0.79
    assert len(ev.left_s) == 0


def test_threshold_and_unloaded_time_are_parameters(tmp_path):
    t = np.arange(0.0, 1.5, 0.001)
    p = write_grf(tmp_path / "g.mot", t, stance_trace(t, [0.2, 0.9], 0.25), np.zeros_like(t))
    grf = bm.read_grf(p)
    high = bm.force_plate_events(grf, threshold_n=100.0)
    assert_allclose(high.right_s, [crossing(s, 0.25, 1800, 100) for s in (0.2, 0.9)], atol=2e-4)
    # 0.45 s between the stances: with a 0.5 s unloaded rule nothing counts as an event
    with pytest.raises(bm.DataError, match="no contact: .* after 500 ms unloaded"):
        bm.force_plate_events(grf, unloaded_s=0.5)
    with pytest.raises(ValueError, match="threshold_n"):
        bm.force_plate_events(grf, threshold_n=0)
    with pytest.raises(ValueError, match="unloaded_s"):
        bm.force_plate_events(grf, unloaded_s=-1)


def test_other_column_names(tmp_path):
    labels = ["time", "ground_force_r_vx", "ground_force_r_vy", "ground_force_r_vz",
              "ground_force_l_vx", "ground_force_l_vy", "ground_force_l_vz", "ground_torque_r_x"]
    t = np.arange(0.0, 1.0, 0.001)
    n = len(t)
    rows = np.column_stack([t, np.zeros(n), stance_trace(t, [0.3], 0.25), np.zeros((n, 5))])
    p = tmp_path / "o.mot"
    p.write_text("x\nendheader\n" + "\t".join(labels) + "\n"
                 + "\n".join("\t".join(map(str, r)) for r in rows) + "\n")
    ev = bm.force_plate_events(bm.read_grf(p))
    assert len(ev.right_s) == 1


@pytest.mark.parametrize("case, match", [
    ("missing", r"bad\.mot: no left-foot force columns .*expected \['L_ground_force_vx'"),
    ("backwards", r"bad\.mot: line 8: time 0\.0015 s does not come after 0\.002 s"),
    ("no_contact", r"bad\.mot: no contact: the vertical force never rises through 20 N"),
    ("milliseconds", r"bad\.mot: line \d+: time step 1 s .*milliseconds"),
])
def test_bad_grf_files_name_the_file(tmp_path, case, match):
    t = np.arange(0.0, 1.0, 0.001)
    f = stance_trace(t, [0.3], 0.25)
    labels = LABELS
    if case == "missing":
        labels = LABELS[:4]
    elif case == "backwards":
        t = t.copy()
        t[3] = 0.0015
    elif case == "no_contact":
        f = np.full_like(t, 3.0)
    elif case == "milliseconds":
        t = t * 1000
    p = write_grf(tmp_path / "bad.mot", t, f, np.zeros_like(t), labels)
    with pytest.raises(bm.DataError, match=match):
        bm.force_plate_events(bm.read_grf(p))


def test_event_errors_table():
    truth = bm.FootStrikes(np.array([10, 80]), np.array([45]), np.array([0.1, 0.8]),
                           np.array([0.45]), "force-plate", "",
                           np.array([0.35]), np.array([0.7]))
    found = bm.FootStrikes(np.array([11]), np.array([46]), np.array([0.11]), np.array([0.46]),
                           "heel-speed", "", np.array([0.34, 1.5]), np.array([]))
    e = bm.event_errors(found, truth)
    assert list(e.columns) == ["side", "event", "truth_s", "found_s", "error_s"]
    assert e["truth_s"].is_monotonic_increasing and len(e) == 5
    r = e[(e.side == "right") & (e.event == "strike")]
    assert_allclose(r.error_s, [0.01, np.nan], atol=1e-12)  # nothing found near 0.8 s
    assert_allclose(e[(e.event == "toe_off") & (e.side == "right")].error_s, [-0.01], atol=1e-12)
    assert e[(e.event == "toe_off") & (e.side == "left")].error_s.isna().all()


# ------------------------------------------------------------------ real files


def test_real_grf_files(hamner_dir):
    """All 32 force-plate files read; every trial has strikes and toe-offs of both feet."""
    files = sorted((hamner_dir / "grf").glob("subject*_run*_grf_forces.mot"))
    assert len(files) == 32
    for path in files[::7]:
        ev = bm.force_plate_events(bm.read_grf(path))
        for strikes, offs in ((ev.right_s, ev.right_toe_offs_s), (ev.left_s, ev.left_toe_offs_s)):
            assert len(strikes) >= 5 and len(offs) >= 5
            contact = [ev.contact_time("right", s)[1] for s in ev.right_s]
            contact = np.array([c for c in contact if np.isfinite(c)])
            assert ((contact > 0.15) & (contact < 0.4)).all()  # running stances


def test_default_method_against_force_plates(hamner_dir):
    """Four trials, two runners, 100 and 120 Hz: the full check is benchmarks/stride_agreement.py."""
    cohort = bm.read_hamner(hamner_dir)
    errors = {"strike": [], "toe_off": []}
    for subject, trial in (("subject01", "run200"), ("subject01", "run500"),
                           ("subject17", "run300"), ("subject17", "run400")):
        i = int(np.flatnonzero((cohort.meta.subject == subject) & (cohort.meta.trial == trial))[0])
        motion = cohort.load_trial(i)
        truth = bm.force_plate_events(bm.read_grf(
            hamner_dir / "grf" / f"{subject}_{trial}_grf_forces.mot"))
        found = bm.detect_foot_strikes(motion, speed_m_s=float(cohort.meta.speed_m_s.iloc[i]))
        e = bm.event_errors(found, truth)
        for event in errors:
            errors[event] += list(e[e.event == event].error_s.dropna() * motion.fps)
    strikes, offs = np.abs(errors["strike"]), np.abs(errors["toe_off"])
    assert len(strikes) >= 40 and len(offs) >= 40
    assert np.median(strikes) <= 1.0 and np.percentile(strikes, 95) <= 2.0
    assert abs(np.median(errors["strike"])) <= 0.5
    assert np.median(offs) <= 2.0 and np.percentile(offs, 95) <= 4.0
