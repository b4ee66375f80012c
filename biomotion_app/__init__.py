"""The Streamlit app's pages (``streamlit run app.py``).

One module per page; each draws widgets, calls :mod:`biomotion` and holds no
modelling logic.  :mod:`biomotion_app._shared` has the cohort picker, the
cached loaders and fits, and the download helpers.
"""

#: (file, title, icon) of each page, in menu order; app.py wires them.
PAGES: tuple[tuple[str, str, str], ...] = (
    ("data.py", "Data", ":material/table_chart:"),
    ("pca.py", "PCA explorer", ":material/tune:"),
    ("parallel.py", "Parallel analysis", ":material/stacked_line_chart:"),
    ("regression.py", "Regression", ":material/functions:"),
    ("validation.py", "Validation", ":material/fact_check:"),
    ("generator.py", "Generator", ":material/directions_run:"),
    ("quiz.py", "Real or synthetic?", ":material/visibility:"),
    ("own_data.py", "Your own data", ":material/upload_file:"),
)
