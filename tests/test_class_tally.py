"""The quiz's score against chance and its class tally: the store, and two sessions pooling."""

from __future__ import annotations

import threading

import pytest
from hypothesis import example, given
from hypothesis import strategies as st
from scipy import stats

import biomotion as bm
from biomotion_app import quiz
from biomotion_app._class_tally import CODE, ClassTally, class_code, server_tally

from _app import app


def test_score_shows_the_binomial_p_value_against_chance():
    assert quiz.CHANCE == 0.5
    assert quiz.score_text({"right": 0, "total": 0}) == "no guess yet"
    # The teaching box's figure: 7 of 10 right happens by guessing 17 % of the time.
    assert quiz.score_text({"right": 7, "total": 10}) == "7 of 10 (70 %), p = 0.17"
    assert quiz.p_value(7, 10) == pytest.approx(sum(stats.binom.pmf(k, 10, 0.5) for k in range(7, 11)),
                                                rel=1e-12)
    assert quiz.p_value(0, 10) == 1.0 and quiz.p_value(10, 10) == pytest.approx(0.5 ** 10)


@pytest.mark.parametrize("text, code", [(None, None), ("  ", None), ("bio-3a", "BIO-3A"),
                                        (" Lab7 ", "LAB7")])
def test_class_code_is_normalised(text, code):
    assert class_code(text) == code


@pytest.mark.parametrize("text", ["ab", "x" * 25, "ann@uni.edu", "class 1", "<b>", "=1+1"])
def test_a_class_code_that_is_not_one_is_refused_by_name(text):
    with pytest.raises(ValueError, match=r"class code .* is not a code: expected 3-24 letters"):
        class_code(text)


@example("\U000e0000" * 40)  # quoted as ten characters each: the message was 420 long
@given(st.text(max_size=40))
def test_class_code_accepts_only_codes(text):
    try:
        code = class_code(text)
    except ValueError as exc:
        assert "expected 3-24 letters, digits or hyphens" in str(exc)
        assert len(str(exc)) < 200  # a long input is cut in the message
    else:
        assert code is None or (CODE.fullmatch(code) and code == code.upper())


def test_tally_is_bounded_in_codes_and_guesses():
    tally = ClassTally(max_codes=2, max_guesses=3)
    assert [tally.add("A1B", r) for r in (True, False, True, True)] == [True, True, True, False]
    assert tally.counts("A1B") == {"right": 2, "total": 3}
    tally.add("C2D", True)
    tally.add("A1B", True)            # refused (full), but it makes A1B the most recent code
    tally.add("E3F", False)           # a third code drops the least recently used one, C2D
    assert len(tally) == 2 and tally.counts("C2D") == {"right": 0, "total": 0}
    assert tally.counts("A1B") == {"right": 2, "total": 3} and tally.counts("E3F")["total"] == 1
    tally.counts("A1B")["total"] = 99  # a copy: the store cannot be changed from outside
    assert tally.counts("A1B")["total"] == 3
    with pytest.raises(ValueError, match=r"max_codes=0.*expected at least 1"):
        ClassTally(0, 5)
    server = server_tally()
    assert (server.max_codes, server.max_guesses) == (bm.LIMITS["class_codes"][1],
                                                      bm.LIMITS["class_guesses"][1])


def test_tally_counts_every_guess_of_many_threads():
    tally = ClassTally(max_codes=4, max_guesses=100_000)

    def play():
        for k in range(1000):
            tally.add("LAB-1", k % 4 == 0)

    threads = [threading.Thread(target=play) for _ in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert tally.counts("LAB-1") == {"right": 2000, "total": 8000}


def _play(at, code: str, right: bool):
    """Type the class code, then guess the current pair right or wrong."""
    at.text_input(key=quiz.CLASS).input(code).run()
    real = at.session_state[quiz.ROUND]["real"]
    at.button(key=f"quiz_guess_{'AB'[real if right else 1 - real]}").click().run()
    assert not at.exception, [e.value for e in at.exception]
    return at


def test_two_sessions_pool_their_guesses_under_one_class_code():
    """Two students' sessions on one server: each keeps its own score, and the class code
    adds both to one tally that either page shows; a session without the code adds nothing."""
    code = "POOL-TEST-1"
    first, second, outsider = app("quiz"), app("quiz"), app("quiz")
    _play(first, code.lower(), right=True)
    _play(second, code, right=False)
    second.button(key="quiz_next").click().run()
    _play(second, code, right=True)
    real = outsider.session_state[quiz.ROUND]["real"]
    outsider.button(key=f"quiz_guess_{'AB'[real]}").click().run()   # no code typed
    assert first.session_state[quiz.SCORE] == {"right": 1, "total": 1}
    assert second.session_state[quiz.SCORE] == {"right": 1, "total": 2}
    assert server_tally().counts(code) == {"right": 2, "total": 3}
    first.button(key="quiz_class_refresh").click().run()          # the first page, refreshed
    shown = {m.label: m.value for m in first.metric}
    assert shown[f"Class {code}"] == "2 of 3 (67 %), p = 0.5"
    assert shown["Your score"] == "1 of 1 (100 %), p = 0.5"


def test_a_bad_class_code_is_named_and_counts_nothing():
    at = app("quiz")
    at.text_input(key=quiz.CLASS).input("**me**@school").run()
    assert not at.exception
    assert "is not a code" in at.error[0].value
    assert "\\*\\*me\\*\\*" in at.error[0].value  # shown as typed, not as markup
    before = len(server_tally())
    real = at.session_state[quiz.ROUND]["real"]
    at.button(key=f"quiz_guess_{'AB'[real]}").click().run()
    assert at.session_state[quiz.SCORE] == {"right": 1, "total": 1}
    assert len(server_tally()) == before
