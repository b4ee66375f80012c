"""Text from data shown as itself in Streamlit's markdown, never as markup.

``st.markdown``, ``st.caption``, ``st.success``, ``st.error``, ``st.warning``,
``st.info`` and ``st.write`` render their text as GitHub-flavoured markdown
with Streamlit's extensions (``:red[...]`` colours, ``:material/...:`` icons,
``:smile:`` emoji, ``$...$`` LaTeX).  A cohort label, a zip or file name, a
subject's name or an error message quoting a cell comes from a user, so an
upload named ``x ![p](https://evil.example/t.png) [login](javascript:alert(1))``
would otherwise load an external image and show a link.

:func:`literal` puts a backslash (CommonMark's escape, which makes the next
punctuation character plain text) before every character that can start
markup inline: ``\\ ` * [ ] < > & # | ~ $ : @`` (links, images, code, emphasis,
HTML and autolinks ``<...>``, entities, headings, tables, strikethrough, LaTeX,
Streamlit's directives), an ``_`` that is not inside a word (an intraword
``_`` opens no emphasis), and a list's or rule's mark at the start (``-``,
``+``, the ``.`` or ``)`` of ``1.``).  Line breaks become spaces, so no other
block can start.  Everything else is left alone, so a file name such as
``trials/S01_T1.bvh`` reads (and searches) as written.

Escapes are not enough for two rules that Streamlit's page applies to the
text after markdown is parsed (so after escapes are resolved): GitHub's
autolink literals (``https://...``, ``www.``..., ``name@host``) and Material
icons (``:material/home:``).  There a WORD JOINER (U+2060, invisible and never
a line break) splits the pattern: before the ``:`` of a ``scheme://``, after
``www``, before an ``@``, after the ``:`` of ``:material/``.  The text still
reads as written; copied, it carries those invisible characters.

Use it on every piece of data that reaches markdown, and on whole messages
that quote data (their own wording has no markup to lose).
"""

from __future__ import annotations

import re

__all__ = ["literal", "WORD_JOINER"]

_ALWAYS = re.compile(r"([\\`*\[\]<>&#|~$:@])")
_LOOSE_UNDERSCORE = re.compile(r"(?<![0-9A-Za-z])_|_(?![0-9A-Za-z])")
#: Invisible, and splits a pattern the page would still turn into a link or an icon.
WORD_JOINER = "\u2060"
_JOINS = re.compile(r"(?i)(?<=[a-z0-9])(?=://)|(?<=www)(?=\.)|(?=@)|(?<=:)(?=material/)")
_LIST_START = re.compile(r"^(\s*)([-+])|^(\s*\d+)([.)])")
_LINE_BREAKS = re.compile(r"[\r\n\u0085\u2028\u2029]+")


def literal(text) -> str:
    """``text`` escaped so that Streamlit's markdown shows it as written.

    Parameters
    ----------
    text : object
        Converted with ``str``.

    Returns
    -------
    str
        The text with a backslash before each character that could start
        markup (see the module docstring) and line breaks as spaces.
    """
    out = _JOINS.sub(WORD_JOINER, _LINE_BREAKS.sub(" ", str(text)))
    out = _ALWAYS.sub(r"\\\1", out)
    out = _LOOSE_UNDERSCORE.sub(r"\\_", out)
    # a bullet ("- ", "+ ") or ordered ("1. ", "1) ") list, or a rule ("---"), at the start
    return _LIST_START.sub(lambda m: (m[1] if m[2] else m[3]) + "\\" + (m[2] or m[4]), out,
                           count=1)
