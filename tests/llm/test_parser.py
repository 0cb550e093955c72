"""Tests of the strict reply parser `parse_plan` and its inverse `format_plan`."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from zonoreach.llm import PlanParseError, parse_plan
from zonoreach.llm.parser import format_plan

finite = st.floats(allow_nan=False, allow_infinity=False, width=64)
plans = st.integers(1, 12).flatmap(lambda n: arrays(np.float64, (n, 2), elements=finite))


@settings(max_examples=200, deadline=None)
@given(plans)
def test_format_then_parse_round_trips_exactly(plan: np.ndarray) -> None:
    text = format_plan(plan)
    assert "\n" not in text
    back = parse_plan(text, horizon=plan.shape[0])
    assert back.shape == plan.shape
    assert back.dtype == np.float64
    # Bit-exact: the same doubles (the sign of zero may differ, == ignores it).
    assert np.array_equal(back, plan)


@settings(max_examples=100, deadline=None)
@given(
    st.integers(1, 8).flatmap(
        lambda n: arrays(np.float64, (n, 2), elements=st.floats(-1e6, 1e6, width=64))
    ),
    st.integers(0, 6),
)
def test_fixed_decimals_round_trip_within_half_a_unit(plan: np.ndarray, decimals: int) -> None:
    back = parse_plan(format_plan(plan, decimals=decimals), horizon=plan.shape[0])
    # Half a unit in the last place, plus float rounding of the printed value itself.
    tol = 0.5 * 10.0**-decimals + 1e-9 * np.abs(plan)
    assert np.all(np.abs(back - plan) <= tol)


@settings(max_examples=300, deadline=None)
@given(st.text(max_size=80), st.integers(1, 5))
def test_arbitrary_text_raises_only_plan_parse_error(text: str, horizon: int) -> None:
    try:
        plan = parse_plan(text, horizon)
    except PlanParseError as err:
        assert str(err)  # every rejection has a reason
    else:
        assert plan.shape == (horizon, 2) and np.all(np.isfinite(plan))


@settings(max_examples=100, deadline=None)
@given(plans, st.sampled_from(["", " ", "\t", "\n", " \n ", "\r\n", "\t\n\t"]))
def test_separator_with_at_most_one_line_break_is_accepted(plan: np.ndarray, sep: str) -> None:
    v, w = format_plan(plan).split(" ")
    text = "\n  " + v + sep + w + " \n\n"
    assert np.array_equal(parse_plan(text, plan.shape[0]), plan)


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("LVel:[0.1,0.2] AVel:[0.3,-0.4]", [[0.1, 0.3], [0.2, -0.4]]),
        ("  LVel : [ 0.1 , 0.2 ]   AVel :[0.3,-0.4]\n", [[0.1, 0.3], [0.2, -0.4]]),
        ("LVel:[+.5,5.] AVel:[1e-3,-2E+1]", [[0.5, 0.001], [5.0, -20.0]]),
        ("LVel:[0,1]\nAVel:[-0,7]", [[0.0, 0.0], [1.0, 7.0]]),
        ("LVel:[9,1]AVel:[2,3]", [[9.0, 2.0], [1.0, 3.0]]),
        ("LVel:[0.9,-1] AVel:[5,0]", [[0.9, 5.0], [-1.0, 0.0]]),  # not clipped
    ],
)
def test_accepted_forms(text: str, expected: list[list[float]]) -> None:
    plan = parse_plan(text, horizon=2)
    np.testing.assert_array_equal(plan, np.array(expected))


GOOD_W = "AVel:[0.0,0.1]"
GOOD = "LVel:[0.1,0.2] " + GOOD_W


@pytest.mark.parametrize(
    ("text", "reason"),
    [
        ("", "empty"),
        ("  \n\t ", "empty"),
        ("```\n" + GOOD + "\n```", "code fences"),
        ("```text\n" + GOOD + "```", "code fences"),
        ("Sure! " + GOOD, "must start with 'LVel:['"),
        ("Here is the plan:\n" + GOOD, "must start with 'LVel:['"),
        (GOOD + " I hope this helps.", "unexpected text after the AVel array"),
        (GOOD + "\nExplanation: turn left.", "unexpected text after the AVel array"),
        (GOOD + " " + GOOD_W, "unexpected text after the AVel array"),
        (GOOD + ".", "unexpected text after the AVel array"),
        ("LVel:[0.1,0.2]", "'AVel:[...]' missing"),
        ("LVel:[0.1,0.2]   ", "'AVel:[...]' missing"),
        (GOOD_W + " LVel:[0.1,0.2]", "must start with 'LVel:['"),
        ("lvel:[0.1,0.2] avel:[0.0,0.1]", "must start with 'LVel:['"),
        ("LVel:[0.1,0.2] and " + GOOD_W, "expected 'AVel:[' here"),
        ("LVel:[0.1,0.2], " + GOOD_W, "expected 'AVel:[' here"),
        ("LVel:[0.1,0.2] LVel:[0.0,0.1]", "expected label 'AVel', got 'LVel'"),
        ("LVel:[0.1,0.2] AVelocity:[0.0,0.1]", "expected label 'AVel', got 'AVelocity'"),
        ("LVel:[0.1,0.2]\n\n" + GOOD_W, "more than one line break"),
        ("LVel:[0.1,0.2]\n \n" + GOOD_W, "more than one line break"),
        ("LVel:[0.1,,0.2] " + GOOD_W, "LVel element 1 is empty"),
        ("LVel:[0.1,0.2,] " + GOOD_W, "LVel element 2 is empty"),
        ("LVel:[,0.1] " + GOOD_W, "LVel element 0 is empty"),
        ("LVel:[] " + GOOD_W, "LVel array is empty"),
        ("LVel:[0.1,0.2] AVel:[ ]", "AVel array is empty"),
        ("LVel:[nan,0.2] " + GOOD_W, "LVel element 0 is not finite"),
        ("LVel:[0.1,0.2] AVel:[0.0,NaN]", "AVel element 1 is not finite"),
        ("LVel:[inf,0.2] " + GOOD_W, "not finite"),
        ("LVel:[0.1,-Infinity] " + GOOD_W, "not finite"),
        ("LVel:[1e999,0.2] " + GOOD_W, "overflows"),
        ("LVel:[0.1,abc] " + GOOD_W, "LVel element 1 is not a number"),
        ("LVel:[0.1;0.2] " + GOOD_W, "not a number"),
        ("LVel:[0,1 0,2] " + GOOD_W, "not a number"),
        ("LVel:[1_000,0.2] " + GOOD_W, "not a number"),
        ("LVel:[0x1,0.2] " + GOOD_W, "not a number"),
        ("LVel:[\uff10.1,0.2] " + GOOD_W, "not a number"),  # full-width digit
        ("LVel:[0.1 m/s,0.2] " + GOOD_W, "not a number"),
        ("LVel:[0.1,0.2 " + GOOD_W, "malformed LVel array"),
        ("LVel:[[0.1,0.2]] " + GOOD_W, "malformed LVel array"),
        ("LVel:\n[0.1,0.2] " + GOOD_W, "malformed LVel array"),
        ("LVel:[0.1,\n0.2] " + GOOD_W, "malformed LVel array"),
        ("LVel=[0.1,0.2] " + GOOD_W, "malformed LVel array"),
        ("LVel:(0.1,0.2) " + GOOD_W, "malformed LVel array"),
        ("LVel:[0.1,0.2] AVel:[0.0,0.1", "malformed AVel array"),
        ("LVel:[0.1,0.2] AVel:[0.0]", "LVel has 2 values but AVel has 1"),
        ("LVel:[0.1] AVel:[0.0,0.1]", "LVel has 1 values but AVel has 2"),
        ("LVel:[0.1,0.2,0.3] AVel:[0.0,0.1,0.2]", "expected horizon 2"),
        ('{"LVel": [0.1, 0.2], "AVel": [0.0, 0.1]}', "must start with 'LVel:['"),
    ],
)
def test_malformed_replies_are_rejected_with_reason(text: str, reason: str) -> None:
    with pytest.raises(PlanParseError) as info:
        parse_plan(text, horizon=2)
    assert reason in str(info.value)


def test_plan_parse_error_is_a_value_error() -> None:
    assert issubclass(PlanParseError, ValueError)
    with pytest.raises(ValueError):
        parse_plan("nope", 1)


def test_parse_rejects_wrong_horizon_for_every_other_n() -> None:
    text = format_plan(np.ones((4, 2)))
    for n in range(1, 9):
        if n == 4:
            assert parse_plan(text, n).shape == (4, 2)
        else:
            with pytest.raises(PlanParseError, match="expected horizon"):
                parse_plan(text, n)


@pytest.mark.parametrize(
    ("text", "horizon", "exc", "match"),
    [
        (b"LVel:[0.1] AVel:[0.0]", 1, TypeError, "text must be a str"),
        (None, 1, TypeError, "text must be a str"),
        ("LVel:[0.1] AVel:[0.0]", 0, ValueError, "horizon must be >= 1"),
        ("LVel:[0.1] AVel:[0.0]", -3, ValueError, "horizon must be >= 1"),
        ("LVel:[0.1] AVel:[0.0]", 1.0, TypeError, "horizon must be a positive int"),
        ("LVel:[0.1] AVel:[0.0]", True, TypeError, "horizon must be a positive int"),
    ],
)
def test_parse_argument_validation(text: object, horizon: object, exc: type, match: str) -> None:
    with pytest.raises(exc, match=match):
        parse_plan(text, horizon)  # type: ignore[arg-type]


def test_parse_accepts_numpy_integer_horizon() -> None:
    assert parse_plan("LVel:[0.1] AVel:[0.0]", np.int64(1)).shape == (1, 2)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("plan", "match"),
    [
        (np.zeros(3), "shape"),
        (np.zeros((3, 3)), "shape"),
        (np.zeros((0, 2)), "shape"),
        (np.zeros((2, 2, 1)), "shape"),
        ([[0.1, np.nan]], "finite"),
        ([[np.inf, 0.0]], "finite"),
        ([["a", "b"]], "numeric"),
    ],
)
def test_format_rejects_bad_plans(plan: object, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        format_plan(plan)  # type: ignore[arg-type]


def test_format_decimals_validation() -> None:
    with pytest.raises(ValueError, match="decimals"):
        format_plan([[0.1, 0.2]], decimals=-1)
    with pytest.raises(TypeError, match="decimals"):
        format_plan([[0.1, 0.2]], decimals=1.5)  # type: ignore[arg-type]


def test_format_layout_matches_the_paper_reply_format() -> None:
    text = format_plan(np.array([[0.5, -0.25], [0.0, 1e-7], [0.125, 3.0]]))
    assert text == "LVel:[0.5,0.0,0.125] AVel:[-0.25,1e-07,3.0]"
