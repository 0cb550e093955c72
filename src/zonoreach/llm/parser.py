"""Strict parser and formatter for the planner reply format ``LVel:[...] AVel:[...]``.

The reply grammar (paper Fig. "prompt", SPEC.md §5) is::

    reply  := ws* "LVel" hs* ":" hs* array sep "AVel" hs* ":" hs* array ws*
    array  := "[" hs* number (hs* "," hs* number)* hs* "]"
    sep    := hs* [newline] hs*          (at most one line break between the arrays)
    number := decimal or scientific literal, e.g. ``0.25``, ``-1``, ``.5``, ``1e-3``

where ``ws`` is any whitespace and ``hs`` is a space or a tab. Labels are case-sensitive.
Anything else — prose before or after the arrays, code fences, ``nan``/``inf``, trailing
commas, swapped labels, arrays of the wrong length — is rejected with a `PlanParseError`
that says why. The parser never clips: out-of-bound values are the safety filter's job.
"""

from __future__ import annotations

import json
import math
import re
from numbers import Integral

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "PlanParseError",
    "format_plan",
    "parse_plan",
    "parse_plan_json",
    "format_plan_json",
    "max_reply_chars",
    "PLAN_LABELS",
    "REPLY_FORMATS",
]

#: Labels of the two arrays, in reply order: linear then angular velocity.
PLAN_LABELS: tuple[str, str] = ("LVel", "AVel")
"""Labels of the two arrays of a reply, ``LVel:[...] AVel:[...]``."""

REPLY_FORMATS: tuple[str, str] = ("text", "json")
"""Reply formats: the paper's one-line ``"text"`` and the structured-output ``"json"``."""

#: Longest reply (characters) the parsers read, per value of the plan: a number of any
#: sane precision fits in far fewer; longer replies are rejected before any parsing work.
MAX_CHARS_PER_VALUE = 64
#: Allowance (characters) for labels, brackets, keys and whitespace of a reply.
MAX_CHARS_OVERHEAD = 512

# ASCII digits only: Python's float() would also accept "1_000" and non-ASCII digits.
_NUMBER = re.compile(r"[+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")
_NON_FINITE = re.compile(r"[+-]?(?:nan|inf|infinity)", re.IGNORECASE)
# One labelled array; the body excludes brackets and line breaks so that a missing
# closing bracket or a multi-line array is reported instead of silently swallowed.
_ARRAY = re.compile(r"(?P<label>[A-Za-z_][A-Za-z0-9_]*)[ \t]*:[ \t]*\[(?P<body>[^\[\]\r\n]*)\]")
_SEP = re.compile(r"[ \t]*(?:\r?\n)?[ \t]*")
_MAX_SNIPPET = 40


class PlanParseError(ValueError):
    """Raised when an LLM reply is not exactly ``LVel:[...] AVel:[...]`` of the horizon.

    The message states the reason (e.g. ``"AVel has 2 values, expected horizon 3"``).

    Examples
    --------
    >>> try:
    ...     parse_plan("hello", horizon=3)
    ... except PlanParseError as err:
    ...     print(err)
    reply must start with 'LVel:[', got 'hello'
    """


def _snippet(text: str) -> str:
    """Return a short repr of ``text`` for error messages."""
    if len(text) > _MAX_SNIPPET:
        text = text[:_MAX_SNIPPET] + "..."
    return repr(text)


def _check_horizon(horizon: object) -> int:
    """Return ``horizon`` as an int after checking it is a positive integer."""
    if isinstance(horizon, bool) or not isinstance(horizon, Integral):
        raise TypeError(f"horizon must be a positive int, got {type(horizon).__name__}")
    if horizon < 1:
        raise ValueError(f"horizon must be >= 1, got {horizon}")
    return int(horizon)


def _parse_numbers(body: str, label: str) -> list[float]:
    """Return the numbers of one array body, raising PlanParseError on any bad element."""
    if not body.strip(" \t"):
        raise PlanParseError(f"{label} array is empty")
    values: list[float] = []
    for i, raw in enumerate(body.split(",")):
        token = raw.strip(" \t")
        if not token:
            raise PlanParseError(f"{label} element {i} is empty (stray comma?)")
        if _NON_FINITE.fullmatch(token):
            raise PlanParseError(f"{label} element {i} is not finite: {token!r}")
        if not _NUMBER.fullmatch(token):
            raise PlanParseError(f"{label} element {i} is not a number: {_snippet(token)}")
        values.append(_finite(token, label, i))
    return values


def _finite(x: str | int | float, label: str, i: int) -> float:
    """Return ``float(x)``, raising PlanParseError if it overflows (element ``i`` of ``label``).

    Both grammars end each element here: a decimal ``1e999`` and a JSON integer of a few
    hundred digits (``float`` raises OverflowError on it) are finite numbers of the reply
    that no float can hold.
    """
    try:
        value = float(x)
    except OverflowError:
        value = math.inf
    if not math.isfinite(value):
        raise PlanParseError(f"{label} element {i} overflows to {value}: {_snippet(str(x))}")
    return value


def _match_array(text: str, pos: int, label: str) -> tuple[list[float], int]:
    """Return the numbers of the array labelled ``label`` at ``pos`` and the end position."""
    m = _ARRAY.match(text, pos)
    rest = text[pos:]
    if m is None:
        if rest.startswith(label):
            raise PlanParseError(
                f"malformed {label} array (expected '{label}:[n1,...,nN]' on one line), "
                f"got {_snippet(rest)}"
            )
        raise PlanParseError(f"expected '{label}:[' here, got {_snippet(rest)}")
    if m.group("label") != label:
        raise PlanParseError(f"expected label '{label}', got '{m.group('label')}'")
    return _parse_numbers(m.group("body"), label), m.end()


def max_reply_chars(horizon: int) -> int:
    """Return the longest reply (characters) `parse_plan` / `parse_plan_json` will read.

    Parameters
    ----------
    horizon : int
        Plan length N (>= 1).

    Returns
    -------
    int
        ``MAX_CHARS_OVERHEAD + MAX_CHARS_PER_VALUE * 2 * N``; longer replies are rejected
        with a `PlanParseError` before any parsing work.

    Raises
    ------
    TypeError
        If ``horizon`` is not an int.
    ValueError
        If ``horizon < 1``.

    Examples
    --------
    >>> max_reply_chars(10)
    1792
    """
    n = _check_horizon(horizon)
    return MAX_CHARS_OVERHEAD + MAX_CHARS_PER_VALUE * 2 * n


def _reply_body(text: object, horizon: object, what: str) -> tuple[str, int]:
    """Return the stripped reply and the horizon N: the checks both reply grammars share.

    Rejects a non-str ``text`` or a bad ``horizon`` (TypeError/ValueError), then, as a
    `PlanParseError`, a reply longer than `max_reply_chars`, an empty one, and one in code
    fences (``what`` names what the reply should hold instead).
    """
    if not isinstance(text, str):
        raise TypeError(f"text must be a str, got {type(text).__name__}")
    n = _check_horizon(horizon)
    cap = MAX_CHARS_OVERHEAD + MAX_CHARS_PER_VALUE * 2 * n
    if len(text) > cap:
        raise PlanParseError(
            f"reply is {len(text)} characters long, more than the {cap} a plan of horizon "
            f"{n} can need"
        )
    s = text.strip()
    if not s:
        raise PlanParseError("reply is empty")
    if s.startswith("```"):
        raise PlanParseError(f"code fences are not allowed; reply with {what} only")
    return s, n


def parse_plan(text: str, horizon: int) -> NDArray[np.float64]:
    """Return the plan encoded in a reply ``LVel:[v1,...,vN] AVel:[w1,...,wN]``.

    Strict by design: the reply must consist of exactly the two labelled arrays, ``LVel``
    first, each with ``horizon`` finite numbers. A reply longer than
    `max_reply_chars` ``(horizon)`` or with more than ``2 * horizon`` values is rejected
    before it is parsed, so the work is bounded by the horizon, not by the reply. Leading
    and trailing whitespace and one optional line break (plus spaces) between the arrays
    are tolerated; anything else, including code fences and explanatory prose, is
    rejected. Values are not clipped.

    Parameters
    ----------
    text : str
        The reply text.
    horizon : int
        Required number of inputs N (>= 1).

    Returns
    -------
    ndarray, shape (N, 2)
        Column 0 is the linear velocity v (m/s), column 1 the angular velocity omega
        (rad/s); row k is the input of step k.

    Raises
    ------
    PlanParseError
        If the reply does not follow the grammar (the message gives the reason).
    TypeError
        If ``text`` is not a str or ``horizon`` is not an int.
    ValueError
        If ``horizon < 1``.

    Examples
    --------
    >>> parse_plan("LVel:[0.1, 0.3] AVel:[-0.2, 0]", horizon=2)
    array([[ 0.1, -0.2],
           [ 0.3,  0. ]])
    """
    s, n = _reply_body(text, horizon, "the two arrays")
    v_label, w_label = PLAN_LABELS
    if not s.startswith(v_label):
        raise PlanParseError(f"reply must start with '{v_label}:[', got {_snippet(s)}")
    if s.count(",") > 2 * n:  # 2 (n - 1) commas are needed; a few more get a precise message
        raise PlanParseError(f"reply has more than {2 * n} values, expected horizon {n}")
    v, pos = _match_array(s, 0, v_label)
    sep = _SEP.match(s, pos)
    assert sep is not None  # the separator pattern also matches the empty string
    pos = sep.end()
    if s[pos : pos + 1] in ("\r", "\n"):
        raise PlanParseError("more than one line break between the arrays (at most one allowed)")
    if pos == len(s):
        raise PlanParseError(f"reply ends after the {v_label} array; '{w_label}:[...]' missing")
    w, pos = _match_array(s, pos, w_label)
    if pos != len(s):
        raise PlanParseError(f"unexpected text after the {w_label} array: {_snippet(s[pos:])}")
    if len(v) != len(w):
        raise PlanParseError(f"{v_label} has {len(v)} values but {w_label} has {len(w)}")
    if len(v) != n:
        raise PlanParseError(f"arrays have {len(v)} values, expected horizon {n}")
    return np.column_stack([np.asarray(v, dtype=float), np.asarray(w, dtype=float)])


def format_plan(plan: ArrayLike, *, decimals: int | None = None) -> str:
    """Return the reply text ``LVel:[...] AVel:[...]`` that encodes ``plan``.

    The inverse of `parse_plan`: with ``decimals=None`` every number is written with the
    shortest representation that round-trips exactly, so
    ``parse_plan(format_plan(p), len(p))`` equals ``p`` bit for bit.

    Parameters
    ----------
    plan : array_like, shape (N, 2)
        Finite inputs ``[v, omega]`` per step, N >= 1.
    decimals : int or None, optional
        If given, write each number in fixed-point with this many decimals (>= 0); the
        round trip is then exact only up to ``0.5 * 10**-decimals``.

    Returns
    -------
    str
        One line, e.g. ``"LVel:[0.1,0.2] AVel:[0.0,-0.5]"``.

    Raises
    ------
    ValueError
        If ``plan`` is not of shape (N, 2) with N >= 1, is not finite, or ``decimals < 0``.
    TypeError
        If ``decimals`` is not an int.

    Examples
    --------
    >>> format_plan([[0.1, 0.0], [0.25, -0.5]])
    'LVel:[0.1,0.25] AVel:[0.0,-0.5]'
    >>> format_plan([[0.123456, 0.0]], decimals=2)
    'LVel:[0.12] AVel:[0.00]'
    """
    try:
        p = np.asarray(plan, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"plan must be a numeric array of shape (N, 2): {exc}") from None
    if p.ndim != 2 or p.shape[1] != 2 or p.shape[0] < 1:
        raise ValueError(f"plan must have shape (N, 2) with N >= 1, got {p.shape}")
    if not np.all(np.isfinite(p)):
        raise ValueError("plan must be finite (no NaN or inf)")
    if decimals is None:
        # repr of a Python float is the shortest string that round-trips exactly.
        def fmt(x: float) -> str:
            return repr(float(x))
    else:
        if isinstance(decimals, bool) or not isinstance(decimals, Integral):
            raise TypeError(f"decimals must be an int or None, got {type(decimals).__name__}")
        if decimals < 0:
            raise ValueError(f"decimals must be >= 0, got {decimals}")
        d = int(decimals)

        def fmt(x: float) -> str:
            return f"{float(x):.{d}f}"

    v_label, w_label = PLAN_LABELS
    v = ",".join(fmt(x) for x in p[:, 0])
    w = ",".join(fmt(x) for x in p[:, 1])
    return f"{v_label}:[{v}] {w_label}:[{w}]"


def _reject_constant(name: str) -> float:
    """``json.loads`` hook: NaN and Infinity are not JSON numbers of a plan."""
    raise PlanParseError(f"non-finite number {name} is not allowed")


def _unique_keys(pairs: list[tuple[str, object]]) -> dict[str, object]:
    """``json.loads`` hook: reject duplicate keys instead of keeping the last one."""
    out: dict[str, object] = {}
    for key, value in pairs:
        if key in out:
            raise PlanParseError(f"duplicate key {key!r}")
        out[key] = value
    return out


def _json_numbers(value: object, label: str, n: int) -> list[float]:
    """Return the ``n`` numbers of the JSON array ``value`` labelled ``label``."""
    if not isinstance(value, list):
        raise PlanParseError(f"{label} must be an array, got {type(value).__name__}")
    if len(value) != n:
        raise PlanParseError(f"{label} has {len(value)} values, expected horizon {n}")
    out: list[float] = []
    for i, x in enumerate(value):
        # bool is an int in Python, but true/false are not numbers of a plan.
        if isinstance(x, bool) or not isinstance(x, (int, float)):
            raise PlanParseError(f"{label} element {i} is not a number: {_snippet(repr(x))}")
        out.append(_finite(x, label, i))
    return out


def parse_plan_json(text: str, horizon: int) -> NDArray[np.float64]:
    """Return the plan encoded in a structured reply ``{"LVel": [...], "AVel": [...]}``.

    The reply the ``"json"`` format asks for (the JSON schema of
    `zonoreach.llm.plan_json_schema`). Strict: the text must be exactly one JSON object
    (surrounding whitespace allowed) with exactly the keys of `PLAN_LABELS`, each an array
    of ``horizon`` finite numbers; duplicate keys, extra keys, ``NaN``/``Infinity``,
    booleans, strings and code fences are rejected. Values are not clipped. Replies longer
    than `max_reply_chars` ``(horizon)`` are rejected before they are parsed.

    Parameters, return value (shape (N, 2): column 0 from ``LVel``, column 1 from ``AVel``)
    and errors as in `parse_plan`; here a `PlanParseError` means that the reply is not such
    an object.

    Examples
    --------
    >>> parse_plan_json('{"LVel": [0.1, 0.3], "AVel": [-0.2, 0]}', horizon=2)
    array([[ 0.1, -0.2],
           [ 0.3,  0. ]])
    >>> try:
    ...     parse_plan_json('{"LVel": [0.1], "AVel": [0.2], "note": "hi"}', horizon=1)
    ... except PlanParseError as err:
    ...     print(err)
    unexpected key(s) ['note']; expected exactly ['LVel', 'AVel']
    """
    s, n = _reply_body(text, horizon, "the JSON object")
    if not s.startswith("{"):
        raise PlanParseError(f"reply must be a JSON object starting with '{{', got {_snippet(s)}")
    try:
        obj = json.loads(s, parse_constant=_reject_constant, object_pairs_hook=_unique_keys)
    except PlanParseError:
        raise
    except (ValueError, RecursionError) as err:
        raise PlanParseError(f"reply is not valid JSON: {err}") from None
    if not isinstance(obj, dict):
        raise PlanParseError(f"reply must be a JSON object, got {type(obj).__name__}")
    labels = list(PLAN_LABELS)
    extra = sorted(k for k in obj if k not in PLAN_LABELS)
    if extra:
        raise PlanParseError(f"unexpected key(s) {extra}; expected exactly {labels}")
    missing = [k for k in labels if k not in obj]
    if missing:
        raise PlanParseError(f"missing key(s) {missing}; expected exactly {labels}")
    v = _json_numbers(obj[PLAN_LABELS[0]], PLAN_LABELS[0], n)
    w = _json_numbers(obj[PLAN_LABELS[1]], PLAN_LABELS[1], n)
    return np.column_stack([np.asarray(v, dtype=float), np.asarray(w, dtype=float)])


def format_plan_json(plan: ArrayLike) -> str:
    """Return the structured reply ``{"LVel": [...], "AVel": [...]}`` that encodes ``plan``.

    The inverse of `parse_plan_json` (exact: numbers are written with ``repr``).

    Parameters
    ----------
    plan : array_like, shape (N, 2)
        Finite inputs per step, N >= 1.

    Returns
    -------
    str
        One JSON object on one line.

    Raises
    ------
    ValueError
        If ``plan`` is not of shape (N, 2) with N >= 1 or is not finite.

    Examples
    --------
    >>> format_plan_json([[0.1, 0.0], [0.25, -0.5]])
    '{"LVel": [0.1, 0.25], "AVel": [0.0, -0.5]}'
    """
    format_plan(plan)  # validates the shape and finiteness
    p = np.asarray(plan, dtype=float)
    v_label, w_label = PLAN_LABELS
    return json.dumps({v_label: [float(x) for x in p[:, 0]], w_label: [float(x) for x in p[:, 1]]})
