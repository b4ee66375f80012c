"""biomotion app: ``streamlit run app.py``.

Only wires the pages of :mod:`biomotion_app`; each page module draws its own
content.  The sidebar (cohort and model settings) is shared by every page.
"""

from pathlib import Path

import streamlit as st

from biomotion_app import PAGES, _shared

HERE = Path(__file__).resolve().parent


def main() -> None:
    st.set_page_config(page_title="biomotion", page_icon=":material/directions_run:",
                       layout="wide")
    pages = [st.Page(HERE / "biomotion_app" / file, title=title, icon=icon,
                     default=(i == 0))
             for i, (file, title, icon) in enumerate(PAGES)]
    page = st.navigation(pages)
    _shared.work_pool()  # the worker processes start with the server's first page view
    _shared.preload_validations()
    _shared.sidebar()
    page.run()


# Streamlit runs this file as __main__; the worker processes (biomotion_app/_work_pool.py,
# started with spawn) import it as __mp_main__ and must not run the app.
if __name__ == "__main__":
    main()
