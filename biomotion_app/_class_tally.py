"""The quiz's class tally: guesses pooled under a class code, in the server's memory.

A teacher gives the class a code; every session that types it adds its quiz
guesses (right or not, nothing else: no name, no answer, no address) to that
code's count, so the teacher can show the class's score and its p-value.  The
store is one per server process (``st.cache_resource``), guarded by a lock
because sessions run in threads, and bounded: at most ``max_codes`` codes
(the least recently used one is dropped for a new one) and ``max_guesses``
guesses per code (then it stops counting and says so).  A restart forgets it.
"""

from __future__ import annotations

import re
import threading
from collections import OrderedDict

import streamlit as st

import biomotion as bm

#: What a class code may be: letters, digits and hyphens (3-24), nothing a person is.
CODE = re.compile(r"[A-Za-z0-9-]{3,24}")


def class_code(text: str | None) -> str | None:
    """The class code typed, normalised (upper case), or None when nothing was typed.

    Raises
    ------
    ValueError
        For text that is not a code, naming it and what a code is.
    """
    text = (text or "").strip()
    if not text:
        return None
    if not CODE.fullmatch(text):
        shown = repr(text)  # cut after quoting: one odd character may quote as ten
        shown = shown if len(shown) <= 40 else shown[:40] + "..."
        raise ValueError(f"class code {shown} is not a code: expected 3-24 letters, digits "
                         "or hyphens, e.g. BIO-3A")
    return text.upper()


class ClassTally:
    """Right and total guesses per class code, bounded and thread-safe.

    Parameters
    ----------
    max_codes : int
        Codes kept; a new code beyond them drops the least recently used one.
    max_guesses : int
        Guesses counted per code; beyond them :meth:`add` counts nothing.
    """

    def __init__(self, max_codes: int, max_guesses: int):
        if max_codes < 1 or max_guesses < 1:
            raise ValueError(f"max_codes={max_codes}, max_guesses={max_guesses}; "
                             "expected at least 1 each")
        self.max_codes, self.max_guesses = int(max_codes), int(max_guesses)
        self._counts: OrderedDict[str, dict] = OrderedDict()
        self._lock = threading.Lock()

    def add(self, code: str, right: bool) -> bool:
        """Count one guess under ``code``; False (nothing counted) once the code is full."""
        with self._lock:
            counts = self._counts.setdefault(code, {"right": 0, "total": 0})
            self._counts.move_to_end(code)
            while len(self._counts) > self.max_codes:
                self._counts.popitem(last=False)
            if counts["total"] >= self.max_guesses:
                return False
            counts["total"] += 1
            counts["right"] += int(bool(right))
            return True

    def counts(self, code: str) -> dict:
        """``{"right": int, "total": int}`` of ``code`` (zeros for a code not seen), a copy."""
        with self._lock:
            return dict(self._counts.get(code, {"right": 0, "total": 0}))

    def __len__(self) -> int:
        with self._lock:
            return len(self._counts)


@st.cache_resource(show_spinner=False)
def server_tally() -> ClassTally:
    """The server's one tally, bounded by ``bm.LIMITS`` (docs/security.md)."""
    return ClassTally(int(bm.LIMITS["class_codes"][1]), int(bm.LIMITS["class_guesses"][1]))
