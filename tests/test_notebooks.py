"""The classroom notebooks: the instructor notebooks are the source, the student versions are made.

``notebooks/NN_*.ipynb`` are the instructor notebooks, edited in JupyterLab like any
notebook; solutions sit between ``### BEGIN SOLUTION`` and ``### END SOLUTION`` lines
(nbgrader's markers), in code cells and in the markdown "Your answer" cells.
``scripts/student_notebooks.py`` makes the student versions.  These tests

* check every lesson's framing (goals, duration, needs; take-aways, discussion
  questions, references), that every exercise has code and a written answer, and that
  the committed files carry no outputs;
* check that a student version holds no line of any solution;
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

import importlib.util
import json
import re
import shutil
import sys
import time
from pathlib import Path

import nbclient  # in requirements-test.txt: a missing client must fail, not skip
import nbclient.exceptions
import nbformat
import pytest

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOK_DIR = ROOT / "notebooks"
LESSONS = sorted(NOTEBOOK_DIR.glob("[0-9][0-9]_*.ipynb"))
#: Wall-clock limit per notebook (s).  The lessons take 6-30 s on the 2-core development
#: machine; the limit leaves room for a busy machine.
NOTEBOOK_LIMIT_S = 180
CLAIM_PREFIX = "*From the output:*"


def _script():
    spec = importlib.util.spec_from_file_location("student_notebooks",
                                                  ROOT / "scripts" / "student_notebooks.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules.setdefault(spec.name, module)
    spec.loader.exec_module(module)
    return sys.modules[spec.name]


student = _script()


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
    try:
        student.student_version(nb, name)
    except student.SolutionMarkerError as exc:
        problems.append(str(exc))
    return problems


def test_five_lessons():
    assert [p.stem[:2] for p in LESSONS] == ["01", "02", "03", "04", "05"], _ids(LESSONS)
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
    assert regions == sum(len(_regions(c.source)) for c in nb.cells) >= 4
    solution_lines = {line.strip() for c in nb.cells for r in _regions(c.source)
                      for line in r.splitlines() if len(line.strip()) > 25}
    student_lines = {line.strip() for line in text.splitlines()}
    leaked = sorted(solution_lines & student_lines)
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


def test_stub_keeps_starter_code_and_indentation():
    nb = nbformat.v4.new_notebook(cells=[
        nbformat.v4.new_code_cell("x = 1\nfor i in range(3):\n    ### BEGIN SOLUTION\n    x += i\n"
                                  "    ### END SOLUTION\nprint(x)", id="c"),
        nbformat.v4.new_markdown_cell("**Your answer.**\n\n### BEGIN SOLUTION\nSix.\n### END SOLUTION",
                                      id="m")])
    handout, regions = student.student_version(nb)
    assert regions == 2
    assert handout.cells[0].source == "x = 1\nfor i in range(3):\n    # YOUR CODE HERE\nprint(x)"
    assert handout.cells[1].source == "**Your answer.**\n\nYOUR ANSWER HERE"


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
t1 = next(t for t in truth["trials"] if (t["subject"], t["trial"]) == ("S01", "T1"))
assert f"found {len(a.strikes.right_s)} right foot strikes" in CLAIMS, CLAIMS
assert f"The truth lists {len(t1['right_foot_strikes_s'])} strikes" in CLAIMS, CLAIMS
c = a.candidates.loc[a.chosen]
assert f"this stride lasts {c.duration_s:.3f} s" in CLAIMS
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
counts = {bm.parallel_analysis(obs, n_iter=1000, quantile=0.95, random_state=s).n_retained for s in range(3)}
m = re.search(r"every cell of the table retains (\\d+) components", CLAIMS)
if m:
    assert counts == {int(m.group(1))}, (counts, m.group(0))
else:
    lo, hi = map(int, re.search(r"the count ranges from (\\d+) to (\\d+)", CLAIMS).groups())
    assert lo <= min(counts) and max(counts) <= hi, (counts, lo, hi)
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
# Runner-level test, recomputed with a t-test (equal variances: the same p as the one-way ANOVA).
sig = [pc for pc in per_runner.columns[:-1]
       if stats.ttest_ind(per_runner.loc[per_runner.sex == "F", pc],
                          per_runner.loc[per_runner.sex == "M", pc]).pvalue < 0.05]
assert f"runner means finds it on {', '.join(sig) or 'no PC'}." in CLAIMS, CLAIMS
''',
        "solution": '''
g = bm.BioMotionGenerator(random_state=0).fit(obs)
k = bm.VARIABLES.index("RightLowerLeg.z")
w = g.cycle(age=30, sex="F", height_m=1.70, weight_kg=65, speed_m_s=3.0).values[:, k]
m = g.cycle(age=30, sex="M", height_m=1.70, weight_kg=65, speed_m_s=3.0).values[:, k]
assert f"differ by {np.sqrt(((w - m) ** 2).mean()):.2f} deg RMS at the knee" in CLAIMS, CLAIMS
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


@pytest.mark.parametrize("path", LESSONS, ids=_ids(LESSONS))
def test_student_version_runs_without_shared_data(path, warm_cache, tmp_path, monkeypatch):
    """The handout on a fresh clone: no solutions and no ../shared (the kernel inherits the
    environment, and BIOMOTION_NO_SHARED=1 makes the optional Hamner parts fall back)."""
    monkeypatch.setenv("BIOMOTION_NO_SHARED", "1")
    handout, _ = student.student_version(nbformat.read(path, as_version=4), path.name)
    claims, elapsed = run_notebook(handout, tmp_path, f"student {path.name}", CHECKS[path.stem]["shared"])
    assert claims
    print(f"{path.name} (student, no shared data): {elapsed:.1f} s")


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


def test_binder_configuration():
    """mybinder.org (repo2docker) reads binder/: the package's own requirement files, the
    Python the package requires, and a postBuild that installs biomotion, makes the student
    versions and fills the cache."""
    binder = ROOT / "binder"
    requirements = (binder / "requirements.txt").read_text().split()
    assert {"../requirements.txt", "../requirements-notebooks.txt"} <= set(requirements)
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
