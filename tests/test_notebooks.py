"""The classroom notebooks: the instructor notebooks are the source, the student versions are made.

``notebooks/NN_*.ipynb`` are the instructor notebooks, edited in JupyterLab like any
notebook; solutions sit between ``### BEGIN SOLUTION`` and ``### END SOLUTION`` lines
(nbgrader's markers), in code cells and in the markdown "Your answer" cells.
``scripts/student_notebooks.py`` makes the student versions.  These tests

* check every lesson's framing (goals, duration, needs; take-aways, discussion
  questions, references), that every exercise has code and a written answer, and that
  the committed files carry no outputs;
* check the grading path: nbgrader's cell metadata on every graded cell (its own
  validator, and the roles: solution cells, written answers and autograder tests with
  points, locked prompts), nbgrader's ``generate_assignment`` making the same student
  version as the script, and ``autograde`` giving the solutions full marks and an
  unanswered notebook none;
* check that a student version holds no line of any solution or hidden test, and that
  the hidden tests fail on it (so they can fail) while they pass in the instructor run;
* execute every instructor notebook (with the real Hamner data when ../shared has it)
  and every student version (without it, as on a fresh clone), each on a fresh
  ``python3`` kernel, with the kernel's working folder in a temporary directory;
* check the data-dependent sentences: every *From the output* paragraph is written by the
  notebook's code, and after each run a check cell recomputes the facts those
  paragraphs (and the fixed text beside them) state, by other means where there are
  other means, and compares;
* edit a lesson's markdown as a teacher would in JupyterLab, save it as JupyterLab does,
  and run the checks and the student version again.

The notebooks read the bundled cohorts through the library's cache; the fixture below
fills that cache once, so that a cold cache (about a minute on a fresh machine) is not
charged to the first notebook.
"""

from __future__ import annotations

import copy
import importlib.util
import json
import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import nbclient  # in requirements-test.txt: a missing client must fail, not skip
import nbclient.exceptions
import nbformat
import pytest

pytestmark = pytest.mark.slow  # each lesson runs in a kernel

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOK_DIR = ROOT / "notebooks"
LESSONS = sorted(NOTEBOOK_DIR.glob("[0-9][0-9]_*.ipynb"))
#: Wall-clock limit per notebook (s).  The lessons take 5-50 s on the 2-core development
#: machine (lesson 5 the longest); the limit leaves room for a busy machine.
NOTEBOOK_LIMIT_S = 180
CLAIM_PREFIX = "*From the output:*"


def _script(name: str):
    spec = importlib.util.spec_from_file_location(name, ROOT / "scripts" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules.setdefault(spec.name, module)
    spec.loader.exec_module(module)
    return sys.modules[spec.name]


student = _script("student_notebooks")
course_script = _script("nbgrader_course")


def _ids(paths):
    return [p.stem for p in paths]


# --------------------------------------------------------------------------- structure

def _regions(source: str) -> list[str]:
    """The text of each solution region of a cell."""
    return re.findall(rf"^[ \t]*{student.BEGIN}[ \t]*\n(.*?)^[ \t]*{student.END}[ \t]*$",
                      source, re.M | re.S)


def lesson_problems(nb: nbformat.NotebookNode, name: str) -> list[str]:
    """What a lesson lacks, in words (empty when it passes)."""
    problems = []
    try:
        nbformat.validate(nb)
    except nbformat.ValidationError as exc:
        problems.append(f"not a valid notebook: {exc.message}")
    if nb.metadata.get("kernelspec", {}).get("name") != "python3":
        problems.append("kernelspec is not python3")
    cells = nb.cells
    for i, cell in enumerate(cells):
        if cell.cell_type == "code" and (cell.outputs or cell.execution_count is not None):
            problems.append(f"cell {i + 1} has outputs (clear them before committing: "
                            "Edit > Clear Outputs of All Cells, then save)")
    first = cells[0].source if cells and cells[0].cell_type == "markdown" else ""
    for needed in ("# Lesson", "**Duration**", "**You need**", "After this lesson you can"):
        if needed not in first:
            problems.append(f"the first cell lacks {needed!r}")
    markdown = "\n".join(c.source for c in cells if c.cell_type == "markdown")
    for heading in ("## Exercises", "## Take-aways", "## Discussion questions", "## References"):
        if not re.search(rf"^{re.escape(heading)}\s*$", markdown, re.M):
            problems.append(f"no {heading!r} section")
    code_solutions = [i for i, c in enumerate(cells) if c.cell_type == "code" and _regions(c.source)]
    if not 2 <= len(code_solutions) <= 3:
        problems.append(f"{len(code_solutions)} exercises with a code solution; expected 2 or 3")
    for i in code_solutions:  # every code solution is followed by a written answer
        nxt = cells[i + 1] if i + 1 < len(cells) else None
        if nxt is None or nxt.cell_type != "markdown" or not _regions(nxt.source):
            problems.append(f"the solution in cell {i + 1} has no written answer (a markdown "
                            "cell with a solution region) after it")
    problems += grading_problems(nb)
    try:
        student.student_version(nb, name)
    except student.SolutionMarkerError as exc:
        problems.append(str(exc))
    return problems


def _hidden_tests(source: str) -> list[str]:
    return re.findall(rf"^[ \t]*{student.BEGIN_TESTS}[ \t]*\n(.*?)^[ \t]*{student.END_TESTS}[ \t]*$",
                      source, re.M | re.S)


def grading_problems(nb: nbformat.NotebookNode) -> list[str]:
    """What keeps nbgrader from grading the lesson as written (empty when nothing does).

    nbgrader's own validator (``MetadataValidator``: schema, grade ids, points), then the
    roles of every exercise: its prompt locked (read-only), its code an autograded
    answer (solution cell), its written answer graded by hand (solution and grade, with
    points), and after them an autograder test cell (grade, locked, points) whose tests
    are hidden from students.
    """
    from nbgrader.nbgraderformat import MetadataValidator, ValidationError

    problems = []
    try:
        MetadataValidator().validate_nb(copy.deepcopy(nb))
    except ValidationError as exc:
        problems.append(f"nbgrader's validator: {exc}")
    cells = nb.cells
    role = [student.nbgrader_role(c) for c in cells]
    points = [c.metadata.get("nbgrader", {}).get("points") for c in cells]
    for i, c in enumerate(cells):
        if _regions(c.source) and not role[i]["solution"]:
            problems.append(f"cell {i + 1} holds a solution but is not an nbgrader solution cell")
        if _hidden_tests(c.source) and not (role[i]["grade"] and role[i]["locked"] and points[i]):
            problems.append(f"cell {i + 1} holds hidden tests but is not a locked grade cell with points")
    for i in (i for i, c in enumerate(cells) if c.cell_type == "code" and _regions(c.source)):
        if i == 0 or cells[i - 1].cell_type != "markdown" or not role[i - 1]["locked"]:
            problems.append(f"the exercise prompt before cell {i + 1} is not locked (read-only)")
        answer = i + 1 < len(cells) and role[i + 1]
        if not (answer and answer["grade"] and answer["solution"] and points[i + 1]):
            problems.append(f"the written answer after cell {i + 1} is not a graded answer with points")
        tests = i + 2 < len(cells) and cells[i + 2]
        if not (tests and role[i + 2]["grade"] and not role[i + 2]["solution"]
                and _hidden_tests(tests.source)):
            problems.append(f"no autograder test cell (hidden tests) after the answer to cell {i + 1}")
    return problems


def test_five_lessons_and_an_optional_sixth():
    assert [p.stem[:2] for p in LESSONS] == ["01", "02", "03", "04", "05", "06"], _ids(LESSONS)
    assert "(optional)" in nbformat.read(LESSONS[-1], as_version=4).cells[0].source.splitlines()[0]
    assert not (NOTEBOOK_DIR / "solutions").exists(), "solutions live in the lessons now"


@pytest.mark.parametrize("path", LESSONS, ids=_ids(LESSONS))
def test_lesson_is_framed_and_every_exercise_answered(path):
    problems = lesson_problems(nbformat.read(path, as_version=4), path.name)
    assert not problems, f"{path.name}: " + "; ".join(problems)


@pytest.mark.parametrize("path", LESSONS, ids=_ids(LESSONS))
def test_student_version_holds_no_solution(path):
    nb = nbformat.read(path, as_version=4)
    handout, regions = student.student_version(nb, path.name)
    text = "\n".join(c.source for c in handout.cells)
    assert student.BEGIN not in text and student.END not in text
    assert student.BEGIN_TESTS not in text and student.END_TESTS not in text
    assert regions == sum(len(_regions(c.source)) for c in nb.cells) >= 4
    solution_lines = {line.strip() for c in nb.cells for r in _regions(c.source) + _hidden_tests(c.source)
                      for line in r.splitlines() if len(line.strip()) > 25}
    student_lines = {line.strip() for line in text.splitlines()}
    # a line the lesson also has outside every region (boilerplate) is no leak
    region = rf"^[ \t]*({student.BEGIN}|{student.BEGIN_TESTS})[ \t]*\n.*?^[ \t]*({student.END}|{student.END_TESTS})[ \t]*$"
    outside = {line.strip() for c in nb.cells
               for line in re.sub(region, "", c.source, flags=re.M | re.S).splitlines()}
    leaked = sorted((solution_lines & student_lines) - outside)
    assert not leaked, f"{path.name}: solution lines in the student version: {leaked[:3]}"
    assert text.count(student.CODE_STUB) >= 2 and text.count(student.TEXT_STUB) >= 2
    assert [c.id for c in handout.cells] == [c.id for c in nb.cells]
    assert all(c.outputs == [] for c in handout.cells if c.cell_type == "code")


@pytest.mark.parametrize("source, message", [
    ("a\n### BEGIN SOLUTION\nb\n", r"cell 1 \(id x\), line 2: '### BEGIN SOLUTION' is never closed"),
    ("### BEGIN SOLUTION\n### BEGIN SOLUTION\n### END SOLUTION", r"line 2: '### BEGIN SOLUTION' inside"),
    ("b\n### END SOLUTION", r"line 2: '### END SOLUTION' without a '### BEGIN SOLUTION'"),
])
def test_unbalanced_markers_are_reported_by_cell_and_line(source, message):
    nb = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell(source, id="x")])
    with pytest.raises(student.SolutionMarkerError, match=message):
        student.student_version(nb, "lesson.ipynb")


def _graded(cell, grade_id, **flags):
    """``cell`` with nbgrader metadata (flags: solution, grade, locked; points with grade)."""
    cell.metadata["nbgrader"] = {"grade": False, "solution": False, "locked": False,
                                 "schema_version": 3, "grade_id": grade_id, **flags}
    return cell


def test_stub_keeps_starter_code_and_indentation():
    nb = nbformat.v4.new_notebook(cells=[
        _graded(nbformat.v4.new_code_cell("x = 1\nfor i in range(3):\n    ### BEGIN SOLUTION\n    x += i\n"
                                          "    ### END SOLUTION\nprint(x)", id="c"), "c", solution=True),
        _graded(nbformat.v4.new_markdown_cell("**Your answer.**\n\n### BEGIN SOLUTION\nSix.\n### END SOLUTION",
                                              id="m"), "m", solution=True, grade=True, points=1),
        _graded(nbformat.v4.new_code_cell("# tests\nassert x\n### BEGIN HIDDEN TESTS\nassert x == 3\n"
                                          "### END HIDDEN TESTS", id="t"), "t", grade=True, locked=True,
                points=1),
        _graded(nbformat.v4.new_code_cell("y = 2", id="w"), "w", solution=True)])
    handout, regions = student.student_version(nb)
    assert regions == 2
    assert handout.cells[0].source == "x = 1\nfor i in range(3):\n    # YOUR CODE HERE\nprint(x)"
    assert handout.cells[1].source == "**Your answer.**\n\nYOUR ANSWER HERE"
    assert handout.cells[2].source == "# tests\nassert x"          # the visible test stays
    assert handout.cells[3].source == "# YOUR CODE HERE"              # a solution cell, whole
    # nbgrader's LockCells: tests cannot be edited or deleted, answers cannot be deleted
    assert handout.cells[2].metadata["editable"] is False is handout.cells[2].metadata["deletable"]
    assert handout.cells[0].metadata["deletable"] is False and "editable" not in handout.cells[0].metadata


@pytest.mark.parametrize("cell, message", [
    (nbformat.v4.new_code_cell("### BEGIN SOLUTION\nx = 1\n### END SOLUTION", id="x"),
     r"cell 1 \(id x\): a solution region in a cell that is not an nbgrader solution cell"),
    (nbformat.v4.new_code_cell("### BEGIN HIDDEN TESTS\nassert x\n### END HIDDEN TESTS", id="x"),
     r"cell 1 \(id x\): hidden tests in a cell that is not an nbgrader grade cell"),
    (nbformat.v4.new_markdown_cell("Put the answer after BEGIN SOLUTION.", id="x"),
     r"line 1: 'Put the answer after BEGIN SOLUTION.' holds a marker's words"),
])
def test_markers_must_agree_with_the_nbgrader_metadata(cell, message):
    """As nbgrader's generate_assignment: a solution only in a solution cell, hidden tests
    only in a grade cell, and no line it would read as a marker."""
    nb = nbformat.v4.new_notebook(cells=[cell])
    with pytest.raises(student.SolutionMarkerError, match=message):
        student.student_version(nb, "lesson.ipynb")


def test_student_command(tmp_path, capsys):
    out = tmp_path / "handout"
    assert student.main(["-o", str(out)]) == 0
    assert sorted(p.name for p in out.glob("*.ipynb")) == [p.name for p in LESSONS]
    assert "solution region(s) cleared" in capsys.readouterr().out
    # A broken lesson: nothing is written, and the message names the cell.
    bad = tmp_path / "bad.ipynb"
    nb = nbformat.read(LESSONS[0], as_version=4)
    nb.cells[3].source += "\n### BEGIN SOLUTION"
    nbformat.write(nb, bad)
    assert student.main(["-o", str(tmp_path / "none"), str(bad)]) == 2
    assert "bad.ipynb: cell 4" in capsys.readouterr().err
    assert not (tmp_path / "none").exists()
    # The output folder must not hold the instructor notebook itself.
    assert student.main(["-o", str(tmp_path), str(bad)]) == 2


# --------------------------------------------------------------------------- execution

@pytest.fixture(scope="session")
def warm_cache():
    """Fill the library's cohort cache before any notebook is timed."""
    import biomotion as bm

    for name in ("simulated-lab", "bmc-ric"):
        bm.load_observations(name)


def _claims(nb) -> list[str]:
    return [o["data"]["text/markdown"] for c in nb.cells if c.cell_type == "code"
            for o in c.get("outputs", []) if "text/markdown" in o.get("data", {})
            and o["data"]["text/markdown"].startswith(CLAIM_PREFIX)]


def run_notebook(nb, where: Path, label: str, check: str = "") -> tuple[list[str], float]:
    """Execute ``nb`` on a fresh kernel in folder ``where``; then run ``check`` in the same
    kernel with ``CLAIMS`` (the notebook's *From the output* paragraphs, joined) defined."""
    client = nbclient.NotebookClient(nb, timeout=NOTEBOOK_LIMIT_S, kernel_name="python3",
                                     resources={"metadata": {"path": str(where)}})
    start = time.perf_counter()
    with client.setup_kernel():
        try:
            for index, cell in enumerate(nb.cells):
                client.execute_cell(cell, index)
        except nbclient.exceptions.CellExecutionError as exc:
            pytest.fail(f"{label}: a cell failed:\n{exc}")
        except nbclient.exceptions.CellTimeoutError as exc:
            pytest.fail(f"{label}: a cell ran longer than {NOTEBOOK_LIMIT_S} s:\n{exc}")
        elapsed = time.perf_counter() - start
        claims = _claims(nb)
        if check:
            nb.cells.append(nbformat.v4.new_code_cell(f"CLAIMS = {json.dumps(' '.join(claims))}\n{check}"))
            try:
                client.execute_cell(nb.cells[-1], len(nb.cells) - 1)
            except nbclient.exceptions.CellExecutionError as exc:
                pytest.fail(f"{label}: a data-dependent sentence disagrees with the data:\n{exc}")
            finally:
                nb.cells.pop()
    assert elapsed < NOTEBOOK_LIMIT_S, f"{label} took {elapsed:.0f} s; expected under {NOTEBOOK_LIMIT_S} s"
    return claims, elapsed


# Facts recomputed after each lesson runs, in its kernel (so they may use its data
# objects, e.g. `obs`), and compared with the *From the output* paragraphs (CLAIMS) and
# with the fixed text.  SHARED runs in both versions; SOLUTION only in the instructor one.
CHECKS = {
    "01_motion_capture_to_stride": {
        "shared": '''
import re
a = bm.analyse_strides(cohort.load_trial(0), height_m=cohort.meta.loc[0, "height_m"])
# The recordings: the truth file's planned trials plus the repeats of unusable ones.
n_repeats = int(cohort.meta["trial"].str.endswith("r").sum())
assert (len(cohort), len(cohort) - n_repeats) == (truth["n_recordings"], truth["n_planned"])
assert (f"{len(cohort)} recordings of {cohort.meta['subject'].nunique()} runners: "
        f"{truth['n_planned']} planned trials") in CLAIMS, CLAIMS
assert f"and {n_repeats} repeats" in CLAIMS, CLAIMS
t1 = next(t for t in truth["trials"] if (t["subject"], t["trial"]) == ("S01", "T1"))
assert f"found {len(a.strikes.right_s)} right foot strikes" in CLAIMS, CLAIMS
assert f"The truth lists {len(t1['right_foot_strikes_s'])} strikes" in CLAIMS, CLAIMS
c = a.candidates.loc[a.chosen]
assert f"this stride lasts {c.duration_s:.3f} s" in CLAIMS
if HAVE_HAMNER:  # the force-plate check, recomputed with detect_foot_strikes
    found = bm.detect_foot_strikes(h_motion, height_m=h_info["height_m"], speed_m_s=h_info["speed_m_s"])
    plates_again = bm.force_plate_events(bm.read_grf(
        hamner.root / "grf" / f"{h_info['subject']}_{h_info['trial']}_grf_forces.mot"))
    e = bm.event_errors(found, plates_again).dropna()
    strikes = (e.loc[e["event"] == "strike", "error_s"] * h_motion.fps).abs()
    assert f"finds {len(strikes)} strikes of both feet with a median error of {strikes.median():.2f} frames" in CLAIMS, CLAIMS
    assert strikes.median() < 1  # the fixed text: under one frame
''',
        "solution": '''
# The fixed answer says Zeni's event comes early in running: check the sign on this trial.
z = bm.detect_foot_strikes(cohort.load_trial(0), height_m=cohort.meta.loc[0, "height_m"], method="zeni").right_s
true = np.array(t1["right_foot_strikes_s"])
assert np.median(z - true[np.abs(z[:, None] - true[None]).argmin(axis=1)]) < 0
s01 = cohort.meta[cohort.meta["subject"] == "S01"]
d = [bm.analyse_strides(cohort.load_trial(i), height_m=s01.loc[i, "height_m"]).stride_duration_s
     for i in (s01["speed_m_s"].idxmin(), s01["speed_m_s"].idxmax())]
assert f"the stride shortens from {d[0]:.3f} to {d[1]:.3f} s" in CLAIMS, CLAIMS
chosen = {bm.analyse_strides(cohort.load_trial(0), height_m=cohort.meta.loc[0, "height_m"],
                             speed_tolerance=t).chosen for t in (0.02, 0.05, 0.1, 0.2)}
assert ("always the same" in CLAIMS) == (len(chosen) == 1)
''',
    },
    "02_cleaning": {
        "shared": '''
status = report.table.set_index(["subject", "trial"])["status"].replace({"failed": "rejected"})
expected = planted["expected"].reindex(status.index)
assert f"agrees with the truth file on {int((status == expected).sum())} of {len(status)} recordings" in CLAIMS
t = bmc_report.table
for r in t[t["status"] == "rejected"].itertuples():      # rejected runners, named with their strides
    assert f"{r.subject} ({r.n_strides} of {r.n_strides} strides" in CLAIMS, CLAIMS
kept = t[t["status"] == "kept"].assign(dropped=lambda d: d["n_strides"] - d["n_steady"])
top = kept.sort_values("dropped", ascending=False).iloc[0]
assert f"{top.subject} ({top.dropped} of {top.n_strides} strides" in CLAIMS, CLAIMS
assert f"Kept with strides dropped: {int((kept['dropped'] > 0).sum())} runners" in CLAIMS, CLAIMS
# The lesson's own count of bad strides is, runner by runner, what the pipeline dropped.
dropped = kept.set_index("subject")["dropped"]
assert by_runner.loc[by_runner["bad"] < by_runner["of"], "bad"].to_dict() == dropped[dropped > 0].to_dict()
''',
        "solution": '''
strict = bm.rom_table(margin_deg=0).set_index("variable")
cols = [bm.VARIABLES.index(v) for v in strict.index if obs.observed[bm.VARIABLES.index(v)]]
low = strict["low"].to_numpy()[[list(strict.index).index(bm.VARIABLES[j]) for j in cols]]
high = strict["high"].to_numpy()[[list(strict.index).index(bm.VARIABLES[j]) for j in cols]]
W = obs.W[:, :, cols]
n_bad = int(((W < low) | (W > high)).any(axis=(1, 2)).sum())
assert f"without the margin {n_bad} of {len(obs)} kept" in CLAIMS, CLAIMS
# The fixed answer says the range check cannot see the 20 deg spike.
assert "the +20 deg spike at no frame" in CLAIMS, CLAIMS
''',
    },
    "03_pca_parallel_analysis": {
        "shared": '''
import re
assert f"{len(obs)} observations give {len(obs) - 1} components" in CLAIMS
knee = obs.W[:, :, bm.VARIABLES.index("RightLowerLeg.z")]
ph = 100 * knee.argmin(axis=1) / obs.n_samples
assert f"falls between {ph.min():.0f} % and {ph.max():.0f} %" in CLAIMS, CLAIMS
# w0's peak is lower than the typical peak, not than every one (the fixed text says so).
w0_peak = -obs.W[:, :, bm.VARIABLES.index("RightLowerLeg.z")].mean(axis=0).min()
assert f"{int((-knee.min(axis=1) < w0_peak).sum())} of the {len(obs)} observations peak lower still" in CLAIMS
assert -knee.min(axis=1).mean() > w0_peak
counts = {bm.parallel_analysis(obs, n_iter=1000, quantile=0.95, random_state=s).n_retained for s in range(3)}
m = re.search(r"every cell of the table retains (\\d+) components", CLAIMS)
if m:
    assert counts == {int(m.group(1))}, (counts, m.group(0))
else:
    lo, hi = map(int, re.search(r"the count ranges from (\\d+) to (\\d+)", CLAIMS).groups())
    assert lo <= min(counts) and max(counts) <= hi, (counts, lo, hi)
# The nulls: each count recomputed, and the fixed text's claim that the null moves the
# threshold far more than the quantile does.
from threadpoolctl import threadpool_limits
with threadpool_limits(limits=1):
    by_null = {null: bm.parallel_analysis(obs, n_iter=1000 if null == "identity" else 200, null=null)
               for null in bm.PA_NULLS}
k = {null: r.n_retained for null, r in by_null.items()}
assert (f"keeps {k['identity']} components with the paper's null, {k['variances']} with the observed "
        f"variances and {k['permutation']} with permuted columns") in CLAIMS, CLAIMS
# The generators' null: every preset but `matched` keeps the identity null.
assert {name for name in bm.PRESETS if bm.preset_params(name).get("pa_null", "identity") == "identity"} \
    == set(bm.PRESETS) - {"matched"}
assert "the identity null in `mixed`, `paper`, `pls-runner`; the variances null in `matched`" in CLAIMS, CLAIMS
assert f"the identity null keeps {k['identity']} components and the variances null {k['variances']}" in CLAIMS
k0 = k["identity"]
q_lo, q_hi = (bm.parallel_analysis(obs, n_iter=1000, quantile=q).random[k0 - 1] for q in (0.5, 0.99))
null_shift = by_null["variances"].random[k0 - 1] / by_null["identity"].random[k0 - 1] - 1
assert null_shift > 3 * (q_hi / q_lo - 1), (null_shift, q_lo, q_hi)
v = obs.W.reshape(len(obs), -1).var(axis=0, ddof=1)
v = v[v > 0]
assert f"of only {v.sum() ** 2 / (v ** 2).sum():.0f}" in CLAIMS, CLAIMS
# The fixed text says the 0.5 quantile (median) is about Horn's mean rule.
p5 = bm.parallel_analysis(obs, n_iter=1000, quantile=0.5, random_state=0)
ref = p5.to_frame().iloc[:20]
assert np.allclose(ref["random_quantile"], ref["random_mean"], rtol=0.05)
''',
        "solution": '''
k = bm.parallel_analysis(obs, n_iter=20, method="correlation").n_retained
assert f"parallel analysis keeps {k} components" in CLAIMS, CLAIMS
''',
    },
    "04_body_speed_to_motion": {
        "shared": '''
from scipy import stats
r = obs.meta["height_m"].corr(obs.meta["weight_kg"], method="pearson")
assert f"correlate at r = {r:.2f}" in CLAIMS
ratio = bm.MotionPCA().fit(obs).explained_variance_ratio_
assert f"PC1 carries {100 * ratio[0]:.0f} % of the variance" in CLAIMS
# The fixed text says PC1 is mostly style that the inputs cannot predict.
assert np.nanmax(gen.regression_.r2_curves_[0]) < 0.2
# Both gender tests recomputed by hand from the PLS residuals: per trial, and on the runner
# means with a t-test (equal variances: the same p as the one-way ANOVA).
cont = [continuous.index(f) for f in continuous if f in gen.factors_]
E = alpha - reg.intercept_ - (X_in[:, cont] - reg.x_mean_) @ reg.B_.T
pcs = [f"PC{j + 1}" for j in range(E.shape[1])]
trials = pd.DataFrame(E, columns=pcs).assign(subject=obs.meta["subject"].to_numpy(),
                                             sex=obs.meta["sex"].to_numpy())
per_runner = trials.groupby("subject").agg({**{c: "mean" for c in pcs}, "sex": "first"})
def significant(table):
    return [pc for pc in pcs if stats.ttest_ind(table.loc[table.sex == "F", pc],
                                                table.loc[table.sex == "M", pc]).pvalue < 0.05]
assert f"trial-level ANOVA finds gender on {', '.join(significant(trials)) or 'no PC'};" in CLAIMS, CLAIMS
assert f"runner means finds it on {', '.join(significant(per_runner)) or 'no PC'}," in CLAIMS, CLAIMS
assert gen.gender_test == "runner" and not significant(per_runner) and not gen.regression_.b_.any()
# The range-of-motion sentence, from a fresh cycle.
with warnings.catch_warnings():
    warnings.simplefilter("ignore")
    fast = gen.cycle(age=30, sex="M", height_m=1.80, weight_kg=75, speed_m_s=9.0)
assert fast.rom_scale < 1 and f"keeps {100 * fast.rom_scale:.0f} % of the predicted deviation" in CLAIMS
# The written file's physics, read back from the BVH (its own skeleton) by forward kinematics.
import re
back_report = bm.contact_report(bm.read_bvh(out / "woman_3ms.bvh"))
back = back_report[back_report["kind"] == "stance"]
said = float(re.search(r"slides at most ([0-9.]+) % of the running speed", CLAIMS).group(1))
np.testing.assert_allclose(said, 100 * back["slide_fraction"].abs().max(), atol=0.02)
assert (back["floor_mid_m"].abs() < 0.01).all() and np.allclose(back["flight_com_acc_g"], 1, atol=0.15)
# The flight the file gains is the time its stances lose, up to the frames: each of a
# stride's two stances is measured to within a frame of the written motion.
frame_share = 2 / written.fps / stances["stride_s"].median()
gained = phases.flight_fraction + lost_s / stances["stride_s"].median()
assert abs(gained - flight.median()) <= frame_share, (gained, flight.median(), frame_share)
# The power of a t-test on the runner means, by the noncentral t (not statsmodels).
n_f, n_m = int((runner_sex == "F").sum()), int((runner_sex == "M").sum())
df_t, crit = n_f + n_m - 2, stats.t.ppf(0.975, n_f + n_m - 2)
for d_i, said in zip(power["d"], power["power (t-test, runner means)"]):
    nc = d_i * np.sqrt(n_f * n_m / (n_f + n_m))
    np.testing.assert_allclose(said, 1 - stats.nct.cdf(crit, df_t, nc) + stats.nct.cdf(-crit, df_t, nc), atol=1e-6)
assert f"would find them with power {power['power (t-test, runner means)'].iloc[0]:.2f}" in CLAIMS, CLAIMS
# The mixed model's choices, seen in what it predicts: a curved speed effect only with degree 2,
# no height effect when the body inputs are dropped.
def knee_at(**change):
    return default.predict({**{k: [v] for k, v in base.items()}, **{k: [v] for k, v in change.items()}},
                           range_of_motion=False)[0][:, knee]
step1, step2 = knee_at(speed_m_s=4.0) - knee_at(), knee_at(speed_m_s=5.0) - knee_at(speed_m_s=4.0)
assert (not np.allclose(step1, step2, atol=1e-9)) == (choice["degree"] == 2)
assert (effects.loc["+10 cm of height", "mixed (default)"] < 1e-9) == (choice["penalty"] is None)
assert f"chose a speed effect of degree {choice['degree']}" in CLAIMS, CLAIMS
# The bands: one scale, two multipliers.
band = default.step5_.bands_[default.step5_.cohorts_[0]]
np.testing.assert_allclose(widths, band.curve_multiplier / band.multiplier, rtol=1e-9)
assert (c_default.curve_band >= c_default.band).all() and gen.cycle(**base).band is None
# The top of the app's speed slider, for the app's own starting runner.
import sys
sys.path.insert(0, str(Path(bm.__file__).resolve().parents[1]))   # the repository: the app's pages
from biomotion_app import generator as page
assert page.LIMITS["speed_m_s"][1] == 7.5
for name, g in (("mixed (default)", default), ("pls-runner", gen)):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        c = g.cycle(**app_runner)
    assert f"{100 * c.rom_scale:.0f} %" in CLAIMS.split(f"by the {name} model")[0].rsplit(";", 1)[-1], (name, CLAIMS)
''',
        "solution": '''
import re
g = bm.BioMotionGenerator.from_preset("paper").fit(obs)
k = bm.VARIABLES.index("RightLowerLeg.z")
w = g.cycle(age=30, sex="F", height_m=1.70, weight_kg=65, speed_m_s=3.0).values[:, k]
m = g.cycle(age=30, sex="M", height_m=1.70, weight_kg=65, speed_m_s=3.0).values[:, k]
assert f"woman and man differ by {np.sqrt(((w - m) ** 2).mean()):.2f} deg RMS at the knee" in CLAIMS, CLAIMS
# The fixed answer: in shuffled data the trial-level test finds gender far more often.
trial_rate, runner_rate = map(int, re.search(
    r"in (\\d+) % of the 20 shuffles, the runner-level test in (\\d+) %", CLAIMS).groups())
assert trial_rate > 50 and trial_rate > 2 * runner_rate, (trial_rate, runner_rate)
''',
    },
    "05_does_it_work": {
        "shared": '''
import re
import pingouin  # an independent ICC implementation
rows = [(t, r, v) for t in range(measured.size) for r, v in
        (("measured", measured.ravel()[t]), ("mean", mean_cycle.ravel()[t]))]
table = pd.DataFrame(rows, columns=["target", "rater", "value"])
icc2 = pingouin.intraclass_corr(table, "target", "rater", "value").set_index("Type").loc["ICC(A,1)", "ICC"]
assert f"the grand mean cycle's {icc2:.3f}" in CLAIMS, (icc2, CLAIMS)
# The fixed text: every model's ICC per observation is high (the ICC trap).
icc = pd.concat([r.stats().query("metric == 'icc_per_observation'") for r in results.values()])
assert (icc["mean"] > 0.9).all(), icc
# The joint-group sentence, recomputed from the per-curve rows (not from stats()).
pc = results["loso"].per_curve
mv = pc[(pc["kind"] == "angle") & pc["moving"]]
g = mv.groupby(["model", "group"])["rmse"].mean().unstack()
gain = 100 * (1 - g.loc["generator"] / g.loc["mean_cycle"])
top = gain.idxmax()
assert f"at the {top} ({g.loc['generator', top]:.1f} against {g.loc['mean_cycle', top]:.1f} deg)" in CLAIMS, CLAIMS
d = results["loso"].duration
d = d[d["model"] == "generator"].dropna()
r2 = 1 - ((d["predicted_s"] - d["measured_s"]) ** 2).sum() / ((d["measured_s"] - d["measured_s"].mean()) ** 2).sum()
assert f"predicted with R^2 {r2:.2f}" in CLAIMS, CLAIMS
# The fixed text on the SEM: below the curves' SD while the ICC is positive, below sqrt(2) SD always.
pcg = results["loso"].per_curve
pcg = pcg[(pcg["model"] == "generator") & (pcg["kind"] == "angle") & pcg["moving"]]
assert (pcg.loc[pcg["icc"] > 0, "sem"] <= pcg.loc[pcg["icc"] > 0, "pooled_sd"] + 1e-12).all()
assert (pcg["sem"] <= np.sqrt(2) * pcg["pooled_sd"] * 1.01).all()
assert (f"{int((pcg['icc'] < 0).sum())} of the generator's {len(pcg)} moving curves have an ICC below 0" in CLAIMS
        if (pcg["icc"] < 0).any() else "none of the generator's" in CLAIMS), CLAIMS
# The recap: the paper's gender terms are where the trial-level test finds gender.
trial_terms = paper_fit.gender_table().query("p_trial < @paper_fit.alpha")["PC"].tolist()
assert f"gender terms on {', '.join(trial_terms) or 'no PC'};" in CLAIMS, CLAIMS
# Every comparison stated: its ratio of pooled means recomputed, its verdict read from its interval.
def pooled_ratio(r, model, reference):
    pc = r.per_curve[(r.per_curve["kind"] == "angle") & r.per_curve["moving"]]
    return pc[pc["model"] == model]["rmse"].sum() / pc[pc["model"] == reference]["rmse"].sum()
stated = re.findall(r"([0-9.]+) \\[([0-9.]+), ([0-9.]+)\\] against (.+?) \\(lower on (\\d+) of (\\d+) runners: "
                    r"(better|worse|indistinguishable)\\)", CLAIMS)
assert len(stated) >= 4, stated
for ratio, low, high, name, _, _, said in stated:
    assert said == ("better" if float(high) < 1 else "worse" if float(low) > 1 else "indistinguishable"), said
inverse = {v: k for k, v in NAMES.items()}
for r, claims_part in ((results["loso"], CLAIMS.split("the mixed model's RMSE")[0]),
                       (mixed_results, CLAIMS.split("the mixed model's RMSE")[1])):
    for ratio, *_, name, _, _, _ in re.findall(r"([0-9.]+) \\[([0-9.]+), ([0-9.]+)\\] against (.+?) \\(lower on "
                                              r"(\\d+) of (\\d+) runners: (\\w+)\\)", claims_part):
        reference = inverse.get(name) or next(m for m, label in r.labels.items() if label.endswith(name))
        np.testing.assert_allclose(float(ratio), pooled_ratio(r, "generator", reference), atol=6e-4)
# The bands counted by hand are the library's coverage, exactly.
cov = mixed_results.band_coverage.query("model == 'generator' and group == 'moving'").set_index("kind")["coverage"]
np.testing.assert_allclose(np.mean(np.concatenate([x.ravel() for x in samples])), cov["pointwise"], rtol=1e-12)
np.testing.assert_allclose(in_whole / 100, cov["whole-curve"], rtol=1e-12)
for protocol, low, high in re.findall(r"(loo|loso): difference [-+][0-9.]+ deg \\[([-+][0-9.]+), ([-+][0-9.]+)\\]", CLAIMS):
    low, high = float(low), float(high)
    said = CLAIMS.split(f"{protocol}: difference", 1)[1].split(";")[0]
    assert ("includes 0" in said) == (low <= 0 <= high), said
''',
        "solution": '''
import re
stranger = float(re.search(r"somebody else's stride scores a mean ICC\\(2,1\\) of ([0-9.]+)", CLAIMS).group(1))
assert stranger > 0.85, stranger   # the fixed answer: "far above the 0.75 threshold"
''',
    },
    "06_individual_runners": {
        "shared": '''
# A sampled individual is its style at its inputs: the same person again by gen.cycle.
for c in individuals:
    np.testing.assert_allclose(gen.cycle(**runner, style=c.style).values, c.values, atol=1e-9)
# The crowd's inputs lie inside the training ranges.
for name, (low, high) in gen.input_ranges_.items():
    if name in crowd_inputs:
        assert crowd_inputs[name].between(low - 1e-9, high + 1e-9).all(), name
# Each sampled stride comes from a fold that held out every stride of its runner.
for fold in results.folds:
    held = set(obs.meta["subject"].iloc[fold])
    assert len(held) == 1 and (obs.meta["subject"] == held.pop()).sum() == len(fold)
# The spread ratio's median, by hand: residual SDs around a least-squares line on speed (np.polyfit).
def trend_sd(cycles):
    X = cycles.reshape(len(cycles), -1)[:, moving.ravel()]
    slope, intercept = np.polyfit(speeds, X, 1)
    return np.sqrt(((X - np.outer(speeds, slope) - intercept) ** 2).sum(axis=0) / (len(X) - 2))
real_sd = trend_sd(obs.W)
for cycles, said in ((sampled, "vary {:.2f} times as much"), (averages, "the average runners {:.2f} times")):
    assert said.format(np.median(trend_sd(cycles)[real_sd > 0] / real_sd[real_sd > 0])) in CLAIMS, CLAIMS
# The classifier's binomial p-values, by the binomial distribution's survival function.
n_all = tests["n_real"] + tests["n_synthetic"]
np.testing.assert_allclose(tests["p (binomial, vs 0.5)"], stats.binom.sf(tests["right"] - 1, n_all, 0.5), rtol=1e-9)
# The fixed text: average runners are far less varied than real ones, and easier to tell apart.
assert s_avg.median_ratio < 0.5 and acc["average runners"] > max(0.8, acc["sampled individuals"]), (s_avg, acc)
# The file's physics again, by biomotion's own reader and forward kinematics (not pybvh's).
own = bm.contact_report(bm.read_bvh(out / "individual0.bvh"))
own = own[own["kind"] == "stance"]
assert list(own["side"]) == list(stances["side"])
np.testing.assert_allclose(own["contact_time_s"], stances["contact_time_s"], atol=frame_time + 1e-9)
assert (stances["slide_fraction"].abs() < 0.01).all() and (stances["floor_mid_m"].abs() < 0.01).all()
np.testing.assert_allclose(stances["flight_com_acc_g"], 1, atol=0.05)   # "accelerates downwards at ... g"
own_body = bm.body_report(bm.read_bvh(out / "individual0.bvh"))
for column, tol in (("vertical_range_m", 0.005), ("sway_m", 0.005), ("speed_m_s", 0.01)):
    np.testing.assert_allclose(own_body[column], body[column], atol=tol, err_msg=column)
np.testing.assert_allclose(body["speed_m_s"], runner["speed_m_s"], rtol=0.005)
''',
        "solution": '''
# Exercise 1's fixed answer: while no pose is shrunk, the two people differ by the same at every speed.
whole = same_person[same_person["rom_scale"] == 1]
assert len(whole) >= 2 and np.ptp(whole["gap_deg"]) < 1e-6, same_person
# Exercise 3's: contact falls and flight grows with speed; the file within two frames of the prediction.
assert contact["file_ms"].is_monotonic_decreasing and contact["flight_fraction"].is_monotonic_increasing
assert (contact["file_ms"] - contact["predicted_ms"]).abs().max() <= 2 * 1e3 / 120 + 1e-9, contact
''',
    },
}


@pytest.mark.parametrize("path", LESSONS, ids=_ids(LESSONS))
def test_instructor_notebook_runs_and_its_sentences_hold(path, warm_cache, tmp_path):
    nb = nbformat.read(path, as_version=4)
    checks = CHECKS[path.stem]
    claims, elapsed = run_notebook(nb, tmp_path, path.name, checks["shared"] + checks["solution"])
    claim_cells = [c for c in nb.cells if c.cell_type == "code" and CLAIM_PREFIX in c.source
                   and "HAVE_HAMNER" not in c.source]  # the optional Hamner parts may print none
    assert len(claims) >= len(claim_cells) >= 3, f"{path.name}: a *From the output* cell showed nothing"
    bad = [c for c in claims if re.search(r"\bnan\b|\{|\}", c)]
    assert not bad, f"{path.name}: unfilled or NaN values in {bad}"
    print(f"{path.name} (instructor): {elapsed:.1f} s")


def _failing(tests: list[str]) -> str:
    """Code that runs each autograder test in the kernel and fails if any passes: on an
    unanswered student version every one must fail (the instructor run shows they pass
    on the solutions)."""
    return f'''
_passed = []
for _k, _test in enumerate({json.dumps(tests)}, start=1):
    try:
        exec(_test, globals())
    except Exception:
        pass
    else:
        _passed.append(_k)
assert not _passed, f"the autograder tests of exercise(s) {{_passed}} pass without an answer"
'''


@pytest.mark.parametrize("path", LESSONS, ids=_ids(LESSONS))
def test_student_version_runs_without_shared_data(path, warm_cache, tmp_path, monkeypatch):
    """The handout on a fresh clone: no solutions and no ../shared (the kernel inherits the
    environment, and BIOMOTION_NO_SHARED=1 makes the optional Hamner parts fall back)."""
    monkeypatch.setenv("BIOMOTION_NO_SHARED", "1")
    nb = nbformat.read(path, as_version=4)
    handout, _ = student.student_version(nb, path.name)
    tests = [t for c in nb.cells for t in _hidden_tests(c.source)]
    assert len(tests) >= 2
    claims, elapsed = run_notebook(handout, tmp_path, f"student {path.name}",
                                   CHECKS[path.stem]["shared"] + _failing(tests))
    assert claims
    print(f"{path.name} (student, no shared data): {elapsed:.1f} s")


def test_nbgrader_makes_the_same_handout_and_grades_it(tmp_path, warm_cache):
    """The grading path of TEACHING.md, with nbgrader itself: ``scripts/nbgrader_course.py``,
    ``nbgrader generate_assignment`` of every lesson (the same student version as the
    script's, cell by cell), then ``nbgrader autograde`` of lesson 1 handed in twice: with
    the solutions (every autograded point; the written answers wait for a person) and
    unanswered (no point)."""
    from nbgrader.api import Gradebook

    course = tmp_path / "course"
    assert course_script.main([str(course)]) == 0
    assert course_script.main([str(course)]) == 2  # an existing source notebook is kept
    # nbgrader runs alembic (its database migrations) from PATH: this environment's
    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}"}

    def nbgrader(*args):
        done = subprocess.run([sys.executable, "-m", "nbgrader", *args], cwd=course, env=env,
                              capture_output=True, text=True, timeout=900)
        assert done.returncode == 0, f"nbgrader {' '.join(args)}:\n{done.stdout}\n{done.stderr}"

    def unlocked(cell):
        return {k: v for k, v in cell.metadata.items() if k != "nbgrader"}

    for path in LESSONS:
        name = course_script.assignment_name(path)
        nbgrader("generate_assignment", name)
        release = nbformat.read(course / "release" / name / path.name, as_version=4)
        handout, _ = student.student_version(nbformat.read(path, as_version=4), path.name)
        assert [c.source for c in release.cells] == [c.source for c in handout.cells], path.name
        assert [unlocked(c) for c in release.cells] == [unlocked(c) for c in handout.cells], path.name

    lesson, name = LESSONS[0], "lesson1"
    for who, handed_in in (("key", course / "source"), ("blank", course / "release")):
        (course / "submitted" / who / name).mkdir(parents=True)
        shutil.copy(handed_in / name / lesson.name, course / "submitted" / who / name / lesson.name)
    nbgrader("autograde", name)
    with Gradebook(f"sqlite:///{course / 'gradebook.db'}") as gradebook:
        scores = {who: {g.name: (g.auto_score, g.max_score)
                        for nb in gradebook.find_submission(name, who).notebooks for g in nb.grades}
                  for who in ("key", "blank")}
    tests = sorted(g for g in scores["key"] if g.endswith("-tests"))
    answers = sorted(g for g in scores["key"] if g.endswith("-answer"))
    assert len(tests) == len(answers) == 3, scores
    assert all(scores["key"][g][0] == scores["key"][g][1] > 0 for g in tests), scores["key"]
    assert all(scores["key"][g][0] is None for g in answers), scores["key"]  # graded by hand
    assert all(auto == 0 for auto, _ in scores["blank"].values()), scores["blank"]


def test_teacher_edit_in_jupyterlab_is_kept(tmp_path, warm_cache):
    """A teacher rewrites a paragraph and adds a note in JupyterLab, then saves: the
    lesson still passes every check, and the student version carries the change."""
    source = NOTEBOOK_DIR / "03_pca_parallel_analysis.ipynb"
    edited = tmp_path / source.name
    shutil.copy(source, edited)
    nb = nbformat.read(edited, as_version=4)
    intro = next(i for i, c in enumerate(nb.cells) if c.source.startswith("## The mean runner"))
    nb.cells[intro].source += "\n\nOur class: compare `w0` with your own running video."
    note = nbformat.v4.new_markdown_cell("**Teacher's note.** Ask who has run on a treadmill.")
    nb.cells.insert(intro + 1, note)
    # What JupyterLab writes on save: its kernel and language metadata, 1-space JSON indent.
    nb.metadata["kernelspec"] = {"display_name": "Python 3 (ipykernel)", "language": "python",
                                 "name": "python3"}
    nb.metadata["language_info"] = {"name": "python", "version": "3.11.2", "mimetype": "text/x-python",
                                    "file_extension": ".py", "nbconvert_exporter": "python",
                                    "pygments_lexer": "ipython3",
                                    "codemirror_mode": {"name": "ipython", "version": 3}}
    edited.write_text(nbformat.writes(nb, version=4), encoding="utf-8")

    again = nbformat.read(edited, as_version=4)
    assert lesson_problems(again, edited.name) == []
    out = tmp_path / "student"
    assert student.main(["-o", str(out), str(edited)]) == 0
    handout = nbformat.read(out / edited.name, as_version=4)
    text = "\n".join(c.source for c in handout.cells)
    assert "compare `w0` with your own running video" in text and "Teacher's note" in text
    claims, _ = run_notebook(handout, tmp_path, "edited lesson 3 (student)",
                             CHECKS[source.stem]["shared"])
    assert claims


# --------------------------------------------------------------------------- HTML, Binder

def test_html_export_shares_plotly_and_loads_nothing_from_elsewhere():
    """The docs pages: figures as <div>s drawn by one shared plotly.js, one shared
    stylesheet, computed paragraphs rendered, no script from another site."""
    import plotly.express as px
    import plotly.io as pio

    spec = importlib.util.spec_from_file_location("export_notebooks_html",
                                                  ROOT / "scripts" / "export_notebooks_html.py")
    export = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(export)
    fig = px.line(x=[0, 1, 2], y=[3, 1, 2], title="a figure")
    figure_output = nbformat.v4.new_output("display_data", data={
        export.PLOTLY_MIME: json.loads(pio.to_json(fig)), "text/plain": "<Figure>"})
    claim_output = nbformat.v4.new_output("execute_result", execution_count=1, data={
        "text/markdown": f"{CLAIM_PREFIX} 3 strides."})
    nb = nbformat.v4.new_notebook(cells=[
        nbformat.v4.new_markdown_cell("# Lesson 0: a test"),
        nbformat.v4.new_code_cell("fig.show()", outputs=[figure_output]),
        nbformat.v4.new_code_cell("Markdown(...)", outputs=[claim_output])])
    assert export.plotly_outputs_to_html(nb) == 1
    div = nb.cells[1].outputs[0].data["text/html"]
    assert "Plotly.newPlot" in div and len(div) < 20_000  # the figure only, no plotly.js
    page, css = export.share_styles(export.to_html_page(nb, "Lesson 0"))
    head = page[:page.index("</head>")]
    # plotly.js is the first script, before anything (require.js) that could capture it
    assert head.find("<script") == head.find('<script src="plotly.min.js"></script>') > 0
    assert '<link rel="stylesheet" href="notebook.css">' in head and "<style" not in head
    assert len(css) > 10_000
    assert not re.findall(r'<script[^>]+src="https?://', page), "a script from another site"
    assert "<em>From the output:</em> 3 strides." in page
    assert "Plotly.newPlot" in page


def test_teaching_guide_times_add_up():
    """TEACHING.md's time table is each lesson's own stated duration, its totals are their
    sums, and its 2-hour path runs without gaps from 0:00 to 2:00."""
    teaching = (NOTEBOOK_DIR / "TEACHING.md").read_text()
    rows = dict(((int(n), (int(a), int(b))) for n, a, b in
                 re.findall(r"^\| (\d) \| (\d+) min \| (\d+) min \|$", teaching, re.M)))
    stated = {}
    for path in LESSONS:
        first = nbformat.read(path, as_version=4).cells[0].source
        duration = re.search(r"\*\*Duration\*\* \| (\d+) min in class.*?exercises (\d+) min", first)
        stated[int(path.stem[:2])] = (int(duration.group(1)), int(duration.group(2)))
    assert rows == stated
    total = re.search(r"^\| \*\*total\*\* \| \*\*(\d+) min\*\* \| \*\*(\d+) min\*\* \|$", teaching, re.M)
    assert tuple(map(int, total.groups())) == tuple(map(sum, zip(*stated.values())))
    assert f"**{total.group(1)} min in class and {total.group(2)} min" in teaching
    path_rows = re.findall(r"^\| (\d):(\d\d)-(\d):(\d\d) \|", teaching, re.M)
    minutes = [(60 * int(a) + int(b), 60 * int(c) + int(d)) for a, b, c, d in path_rows]
    assert minutes[0][0] == 0 and minutes[-1][1] == 120
    assert all(end == start for (_, end), (start, _) in zip(minutes, minutes[1:])), minutes


def test_binder_configuration():
    """mybinder.org (repo2docker) reads binder/: the package's own requirement files, the
    Python the package requires, and a postBuild that installs biomotion, makes the student
    versions and fills the cache."""
    binder = ROOT / "binder"
    requirements = (binder / "requirements.txt").read_text().split()
    assert {"../requirements.txt", "../requirements-notebooks.txt"} <= set(requirements)
    # the app inside a student's session, at .../proxy/8501/ (TEACHING.md says how)
    assert any(r.startswith("jupyter-server-proxy") for r in requirements)
    assert "/proxy/8501/" in (NOTEBOOK_DIR / "TEACHING.md").read_text()
    runtime = (binder / "runtime.txt").read_text().strip()
    pyproject = (ROOT / "pyproject.toml").read_text()
    minimum = re.search(r'requires-python = ">=(\d+\.\d+)"', pyproject).group(1)
    assert runtime == f"python-{minimum}"
    post = binder / "postBuild"
    assert post.stat().st_mode & 0o111, "binder/postBuild must be executable"
    script = post.read_text()
    assert script.startswith("#!/bin/bash") and "set -euo pipefail" in script
    assert "pip install --no-deps -e ." in script
    assert "python scripts/student_notebooks.py" in script and (ROOT / "scripts" / "student_notebooks.py").is_file()
    assert "load_observations('simulated-lab')" in script
