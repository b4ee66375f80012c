"""Execute the student version of each lesson and write it as HTML into docs/lessons/.

Students can then read a lesson, with its outputs and interactive figures, without a
kernel.  The student version is exported (no solutions), executed without the Hamner &
Delp data (``BIOMOTION_NO_SHARED=1``: their trials are not redistributed, and a figure
of a trial would carry its values), in a temporary folder.

Plotly figures are written as ``<div>`` elements drawn by one shared copy of plotly.js
(``docs/lessons/plotly.min.js``, from the installed plotly package) instead of one
copy per page, and the template's styles go into one shared ``notebook.css``.  The
pages load nothing from other sites, so they also work from a clone, offline.  Needs
nbconvert (``pip install -e '.[notebooks]'``).

Usage (from the repository root; about two minutes)::

    python scripts/export_notebooks_html.py                  # every lesson -> docs/lessons/
    python scripts/export_notebooks_html.py notebooks/03_pca_parallel_analysis.ipynb
"""

from __future__ import annotations

import argparse
import html
import os
import re
import sys
import tempfile
import time
from pathlib import Path

import nbformat

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "docs" / "lessons"
PLOTLY_MIME = "application/vnd.plotly.v1+json"
PLOTLY_JS = "plotly.min.js"
CSS = "notebook.css"


def plotly_outputs_to_html(nb: nbformat.NotebookNode) -> int:
    """Replace every plotly output by an HTML ``<div>`` that the shared plotly.js draws.

    Returns the number of figures converted.  The figure's JSON is used as it is
    (plotly.js reads its typed arrays), without a second validation pass.
    """
    import plotly.io as pio

    count = 0
    for cell in nb.cells:
        for output in cell.get("outputs", []):
            data = output.get("data", {})
            if PLOTLY_MIME in data:
                fig = dict(data[PLOTLY_MIME])
                fig.setdefault("config", {}).setdefault("responsive", True)
                data["text/html"] = pio.to_html(fig, include_plotlyjs=False, full_html=False,
                                                validate=False)
                del data[PLOTLY_MIME]
                count += 1
    return count


def to_html_page(nb: nbformat.NotebookNode, title: str) -> str:
    """An executed notebook as one HTML page that loads ``plotly.min.js`` beside it."""
    from nbconvert import HTMLExporter

    exporter = HTMLExporter(template_name="lab")
    body, _ = exporter.from_notebook_node(nb, resources={"metadata": {"name": title}})
    # The lessons use neither widgets nor LaTeX: drop the template's require.js and MathJax,
    # which it loads from CDNs, so that a page works offline and loads nothing from elsewhere.
    cdn_script = r'<script[^>]*src="https://cdnjs\.cloudflare\.com/[^"]*(require|mathjax)[^"]*"[^>]*>'
    body = re.sub(cdn_script + r"\s*</script>\s*", "", body, flags=re.I)
    return body.replace("<head>", f'<head>\n<script src="{PLOTLY_JS}"></script>', 1)


def share_styles(page: str) -> tuple[str, str]:
    """Move the template's ``<style>`` blocks (about 0.26 MB, the same on every page) out of
    ``<head>`` into one shared stylesheet.  Returns the page and the stylesheet's text."""
    head_end = page.index("</head>")
    head, rest = page[:head_end], page[head_end:]
    styles = re.findall(r"<style[^>]*>(.*?)</style>", head, flags=re.S)
    head = re.sub(r"<style[^>]*>.*?</style>\s*", "", head, flags=re.S)
    return head + f'<link rel="stylesheet" href="{CSS}">\n' + rest, "\n".join(styles)


def execute(nb: nbformat.NotebookNode, where: Path, timeout: int = 600) -> None:
    import nbclient

    nbclient.NotebookClient(nb, timeout=timeout, kernel_name="python3",
                            resources={"metadata": {"path": str(where)}}).execute()


def export(paths, out_dir: Path = OUT) -> dict[Path, tuple[int, float]]:
    """Export each lesson; returns page -> (figures, seconds)."""
    import plotly.offline
    from student_notebooks import student_version  # beside this script, on its sys.path

    from biomotion import atomic_write

    out_dir.mkdir(parents=True, exist_ok=True)
    with atomic_write(out_dir / PLOTLY_JS) as handle:
        handle.write(plotly.offline.get_plotlyjs())
    os.environ["BIOMOTION_NO_SHARED"] = "1"  # the kernels inherit it
    written = {}
    for path in map(Path, paths):
        start = time.perf_counter()
        nb, _ = student_version(nbformat.read(path, as_version=4), path.name)
        for cell in nb.cells:  # links between the notebooks' own pages, seen from docs/lessons
            if cell.cell_type == "markdown":
                cell.source = re.sub(r"\]\(([A-Z][A-Za-z_]*\.md)\)", r"](../../notebooks/\1)",
                                     cell.source)
        with tempfile.TemporaryDirectory(prefix="biomotion-export-") as tmp:
            execute(nb, Path(tmp))
        figures = plotly_outputs_to_html(nb)
        title = nb.cells[0].source.splitlines()[0].lstrip("# ").strip() if nb.cells else path.stem
        page = out_dir / f"{path.stem}.html"
        text, css = share_styles(to_html_page(nb, html.escape(title)))
        with atomic_write(page) as handle:
            handle.write(text)
        with atomic_write(out_dir / CSS) as handle:  # the same for every page of one template
            handle.write(css)
        written[page] = (figures, time.perf_counter() - start)
    return written


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("notebooks", nargs="*", type=Path,
                        help="instructor notebooks (default: notebooks/NN_*.ipynb)")
    parser.add_argument("-o", "--output", type=Path, default=OUT,
                        help="folder for the pages (default: docs/lessons)")
    args = parser.parse_args(argv)
    paths = args.notebooks or sorted((ROOT / "notebooks").glob("[0-9][0-9]_*.ipynb"))
    try:
        import nbclient.exceptions
        import nbconvert  # noqa: F401
    except ImportError as exc:
        print(f"error: {exc}; install the notebook tools: pip install -e '.[notebooks]'",
              file=sys.stderr)
        return 2
    failed = (nbclient.exceptions.CellExecutionError, nbclient.exceptions.CellTimeoutError,
              ValueError)  # ValueError: unbalanced solution markers
    try:
        written = export(paths, args.output)
    except failed as exc:
        print(f"error: a lesson could not be exported (the pages before it were written):\n{exc}",
              file=sys.stderr)
        return 1
    for page, (figures, seconds) in written.items():
        size = page.stat().st_size / 1e6
        print(f"wrote {page} ({figures} figures, {size:.2f} MB, {seconds:.0f} s)")
    for shared in (args.output / PLOTLY_JS, args.output / CSS):
        print(f"wrote {shared} ({shared.stat().st_size / 1e6:.2f} MB, shared by every page)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
