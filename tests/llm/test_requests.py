"""Request options and bounds of `OpenAIPlanner`, against the local fake server (issue 14
request options; issue 13 caps): extra fields, max_tokens, structured output, hang-up on
timeout, one worker thread and one request in flight, size caps, gzip bombs, malformed
bodies and token usage."""

from __future__ import annotations

import gzip
import json
import threading
import time
import tracemalloc
import zlib
from typing import Any

import numpy as np
import pytest

from zonoreach.llm import OpenAIPlanner, build_prompt, plan_json_schema
from zonoreach.llm.parser import (
    PlanParseError,
    format_plan_json,
    max_reply_chars,
    parse_plan_json,
)
from zonoreach.llm.planners import default_max_tokens

from .fake_server import FakeLLMServer, Scripted, make_obs

SLACK = 0.3


def _planner(url: str, **kw: Any) -> OpenAIPlanner:
    kw.setdefault("model", "fake-model")
    kw.setdefault("timeout", 2.0)
    kw.setdefault("backoff", 0.05)
    return OpenAIPlanner(base_url=url, **kw)


def _workers() -> list[threading.Thread]:
    return [t for t in threading.enumerate() if t.name == "zonoreach-llm-worker"]


# --------------------------------------------------------------------- request options


def test_extra_body_fields_arrive_verbatim(fake_llm: FakeLLMServer) -> None:
    grammar = 'root ::= "LVel:[" num "," num "," num "] AVel:[" num "," num "," num "]"'
    extra = {"grammar": grammar, "seed": 7, "stop": ["\n\n"], "top_k": 1, "cache_prompt": True}
    planner = _planner(fake_llm.url, extra_body=extra)
    extra["seed"] = 99  # the planner copied its argument
    assert planner.plan(make_obs(horizon=3)) is not None
    body = fake_llm.requests[0].body
    assert body["grammar"] == grammar and body["seed"] == 7 and body["stop"] == ["\n\n"]
    assert body["top_k"] == 1 and body["cache_prompt"] is True
    assert body["model"] == "fake-model"  # the planner's own fields are still there


@pytest.mark.parametrize(
    ("extra", "exc", "match"),
    [
        ({"max_tokens": 10}, ValueError, "max_tokens"),
        ({"messages": []}, ValueError, "messages"),
        ({"stream": True}, ValueError, "stream"),
        ({"response_format": {}}, ValueError, "reply_format"),
        ({"seed": float("nan")}, ValueError, "JSON"),
        ({"x": object()}, ValueError, "JSON"),
        ({1: 2}, TypeError, "keys"),
        (["seed"], TypeError, "mapping"),
    ],
)
def test_extra_body_is_validated(extra: Any, exc: type, match: str) -> None:
    with pytest.raises(exc, match=match):
        OpenAIPlanner(base_url="http://127.0.0.1:9/v1", extra_body=extra)


@pytest.mark.parametrize("horizon", [1, 3, 10, 25])
def test_max_tokens_is_sent_and_bounded_by_the_horizon(
    fake_llm: FakeLLMServer, horizon: int
) -> None:
    vals = ",".join(["0.1"] * horizon)
    fake_llm.default = Scripted(content=f"LVel:[{vals}] AVel:[{vals}]")
    planner = _planner(fake_llm.url)
    assert planner.plan(make_obs(horizon=horizon)) is not None
    sent = fake_llm.requests[0].body["max_tokens"]
    assert sent == default_max_tokens(horizon) == 32 + 16 * horizon
    # Bounded, yet room for 2N numbers of up to 7 tokens each plus the labels.
    assert 2 * horizon * 7 < sent <= 32 + 16 * horizon
    explicit = _planner(fake_llm.url, max_tokens=40)
    explicit.plan(make_obs(horizon=horizon))
    assert fake_llm.requests[1].body["max_tokens"] == 40


def test_json_schema_response_format_is_sent_and_its_reply_parses(
    fake_llm: FakeLLMServer,
) -> None:
    obs = make_obs(horizon=4, lo=(0.0, -0.7), hi=(0.4, 0.7))
    plan = np.array([[0.1, 0.0], [0.2, -0.3], [0.3, 0.7], [0.4, -0.7]])
    fake_llm.push(Scripted(content=format_plan_json(plan)))
    planner = _planner(fake_llm.url, reply_format="json")
    got = planner.plan(obs)
    assert got is not None
    np.testing.assert_array_equal(got, plan)
    body = fake_llm.requests[0].body
    rf = body["response_format"]
    assert rf["type"] == "json_schema" and rf["json_schema"]["strict"] is True
    schema = rf["json_schema"]["schema"]
    assert schema == plan_json_schema(obs)
    assert schema["additionalProperties"] is False
    assert set(schema["required"]) == {"LVel", "AVel"}
    lv, av = schema["properties"]["LVel"], schema["properties"]["AVel"]
    assert lv["minItems"] == lv["maxItems"] == av["minItems"] == av["maxItems"] == 4
    assert lv["items"] == {"type": "number", "minimum": 0.1, "maximum": 0.4}  # prompt v floor
    assert av["items"] == {"type": "number", "minimum": -0.7, "maximum": 0.7}
    # The prompt asks for the same object.
    prompt = body["messages"][-1]["content"]
    assert prompt == build_prompt(obs, reply_format="json")
    assert '{"LVel": [v1,v2,...,v4], "AVel": [w1,w2,...,w4]}' in prompt


def test_json_mode_is_strict(fake_llm: FakeLLMServer) -> None:
    planner = _planner(fake_llm.url, reply_format="json")
    bad = [
        "LVel:[0.1,0.1,0.1] AVel:[0,0,0]",  # the text format is not accepted in JSON mode
        '{"LVel": [0.1, 0.1], "AVel": [0, 0, 0]}',
        '{"LVel": [0.1, 0.1, 0.1], "AVel": [0, 0, 0], "why": "x"}',
        '{"LVel": [0.1, 0.1, NaN], "AVel": [0, 0, 0]}',
        '{"LVel": [0.1, 0.1, true], "AVel": [0, 0, 0]}',
        '{"LVel": [0.1, 0.1, "0.1"], "AVel": [0, 0, 0]}',
        '{"LVel": [1, 1, 1], "LVel": [0.1, 0.1, 0.1], "AVel": [0, 0, 0]}',
        '```json\n{"LVel": [0.1, 0.1, 0.1], "AVel": [0, 0, 0]}\n```',
        '{"LVel": [0.1, 0.1, 0.1], "AVel": [0, 0, 0]} and more',
    ]
    for text in bad:
        fake_llm.default = Scripted(content=text)
        assert planner.plan(make_obs(horizon=3)) is None, text
        assert planner.last_error is not None and planner.last_error.startswith("unparsable")
    assert planner.stats.parse_failures == len(bad)


def test_json_object_variant_for_llama_cpp_python(fake_llm: FakeLLMServer) -> None:
    fake_llm.push(Scripted(content='{"LVel": [0.2, 0.2, 0.2], "AVel": [0, 0, 0]}'))
    planner = _planner(fake_llm.url, reply_format="json", response_format_type="json_object")
    assert planner.plan(make_obs(horizon=3)) is not None
    rf = fake_llm.requests[0].body["response_format"]
    assert rf == {"type": "json_object", "schema": plan_json_schema(make_obs(horizon=3))}


def test_text_mode_sends_no_response_format(fake_llm: FakeLLMServer) -> None:
    assert _planner(fake_llm.url).plan(make_obs()) is not None
    assert "response_format" not in fake_llm.requests[0].body


# --------------------------------------------------------------------- time and threads


@pytest.mark.parametrize("timeout", [0.3, 1.0])
def test_slow_server_gives_none_within_timeout_and_is_hung_up(
    fake_llm: FakeLLMServer, timeout: float
) -> None:
    # Retries are allowed, but not past the call's time budget.
    fake_llm.default = Scripted(delay=10.0)
    planner = _planner(fake_llm.url, timeout=timeout, max_retries=3)
    t0 = time.monotonic()
    assert planner.plan(make_obs()) is None
    elapsed = time.monotonic() - t0
    assert timeout - 0.05 <= elapsed <= timeout + SLACK
    assert planner.last_latency is not None and planner.last_latency <= timeout + SLACK
    assert planner.last_error is not None
    assert "timed out" in planner.last_error or "no reply" in planner.last_error
    # The server itself saw the connection drop, not merely the client stop waiting.
    deadline = time.monotonic() + 1.0
    while not fake_llm.hangups and time.monotonic() < deadline:
        time.sleep(0.01)
    assert len(fake_llm.hangups) == 1
    sent = fake_llm.requests[0].time
    assert fake_llm.hangups[0] - sent <= timeout + 0.5
    assert planner.stats.timeouts == 1 and planner.last_hangup is not None
    # The worker winds the hung-up request down on its own thread: soon, not necessarily
    # before plan() returned (on a loaded machine it may take a few scheduler slices).
    deadline = time.monotonic() + 1.0
    while planner.in_flight and time.monotonic() < deadline:
        time.sleep(0.01)
    assert not planner.in_flight


def test_one_worker_thread_and_no_thread_per_call(fake_llm: FakeLLMServer) -> None:
    fake_llm.default = Scripted(delay=10.0)
    planner = _planner(fake_llm.url, timeout=0.15, max_retries=0)
    before = threading.active_count()
    for _ in range(6):
        assert planner.plan(make_obs()) is None
    deadline = time.monotonic() + 2.0
    while len(fake_llm.hangups) < 6 and time.monotonic() < deadline:
        time.sleep(0.01)
    assert len(_workers()) >= 1
    mine = [t for t in _workers() if t is planner._worker]
    assert len(mine) == 1
    # Only the one worker was added: the fake server's handler threads exit once each
    # dropped connection is noticed (given up to 2 s on a loaded machine).
    deadline = time.monotonic() + 2.0
    while threading.active_count() > before + 1 and time.monotonic() < deadline:
        time.sleep(0.01)
    assert threading.active_count() <= before + 1
    assert len(fake_llm.hangups) == 6
    planner.close()
    assert not mine[0].is_alive()


def test_trickling_server_cannot_stretch_the_budget_and_is_hung_up(
    fake_llm: FakeLLMServer,
) -> None:
    # Each byte arrives well within any per-read socket timeout, but the whole body would
    # take ~20 s: only a wall-clock bound on the whole call stops this, and the client
    # then hangs up instead of reading on in the background.
    fake_llm.default = Scripted(trickle=0.1)
    planner = _planner(fake_llm.url, timeout=0.5, max_retries=0)
    t0 = time.monotonic()
    assert planner.plan(make_obs()) is None
    assert time.monotonic() - t0 <= 0.5 + SLACK
    assert planner.last_error is not None and "no reply within" in planner.last_error
    deadline = time.monotonic() + 1.0
    while not fake_llm.hangups and time.monotonic() < deadline:
        time.sleep(0.01)
    assert fake_llm.hangups, "the trickling server never saw the client hang up"


def test_never_more_than_one_request_in_flight(fake_llm: FakeLLMServer) -> None:
    fake_llm.default = Scripted(delay=0.2, content="LVel:[0.1,0.1,0.1] AVel:[0,0,0]")
    planner = _planner(fake_llm.url, timeout=3.0, max_retries=0)
    results: list[Any] = []

    def call() -> None:
        results.append(planner.plan(make_obs()))

    threads = [threading.Thread(target=call) for _ in range(3)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(5.0)
    assert len(results) == 3
    assert fake_llm.max_active == 1  # the requests were served strictly one after another


# --------------------------------------------------------------------- size caps


def _completion(content: str) -> bytes:
    return json.dumps(
        {"choices": [{"index": 0, "message": {"role": "assistant", "content": content}}]}
    ).encode()


def test_huge_reply_is_cut_off_before_parsing(fake_llm: FakeLLMServer) -> None:
    # Issue 13: a 21 MB "LVel:[0.1,...]" reply took 5.7 s with timeout=1.
    huge = _completion("LVel:[" + ",".join(["0.1"] * 5_000_000) + "] AVel:[0]")
    assert len(huge) > 20_000_000
    fake_llm.default = Scripted(raw_body=huge)
    planner = _planner(fake_llm.url, timeout=1.0, max_retries=0)
    t0 = time.monotonic()
    assert planner.plan(make_obs(horizon=3)) is None
    assert time.monotonic() - t0 <= 1.0 + SLACK
    assert planner.last_error is not None and "exceeds" in planner.last_error
    assert planner.stats.too_large == 1


def test_long_reply_under_the_byte_cap_is_not_parsed(fake_llm: FakeLLMServer) -> None:
    text = "LVel:[" + ",".join(["0.1"] * 20_000) + "] AVel:[0]"
    fake_llm.default = Scripted(content=text)
    planner = _planner(fake_llm.url, max_response_bytes=1_000_000)
    assert planner.plan(make_obs(horizon=3)) is None
    assert planner.last_error is not None and "not parsed" in planner.last_error
    assert planner.last_reply is not None and len(planner.last_reply) == max_reply_chars(3)


def test_gzip_bomb_is_cut_off_at_the_cap(fake_llm: FakeLLMServer) -> None:
    # ~40 KB on the wire (under the byte cap), 40 MB once decompressed.
    packer = zlib.compressobj(9, zlib.DEFLATED, 31)  # 31: a gzip stream
    chunk = b" " * (1 << 20)
    parts = [packer.compress(b'{"choices": "')]
    parts += [packer.compress(chunk) for _ in range(40)]
    bomb = b"".join([*parts, packer.compress(b'"}'), packer.flush()])
    assert len(bomb) < 60_000
    assert len(gzip.decompress(bomb)) > 40_000_000
    fake_llm.default = Scripted(raw_body=bomb, headers={"Content-Encoding": "gzip"})
    planner = _planner(fake_llm.url, timeout=2.0, max_retries=0)
    tracemalloc.start()
    try:
        assert planner.plan(make_obs()) is None
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert planner.last_error is not None and "decompressed" in planner.last_error
    assert peak < 5_000_000  # bytes: the cap is ~73 KB, nowhere near 40 MB


def test_gzip_reply_within_the_cap_is_decoded(fake_llm: FakeLLMServer) -> None:
    body = gzip.compress(_completion("LVel:[0.3,0.3,0.3] AVel:[0,0,0]"))
    fake_llm.default = Scripted(raw_body=body, headers={"Content-Encoding": "gzip"})
    plan = _planner(fake_llm.url).plan(make_obs())
    assert plan is not None and np.all(plan[:, 0] == 0.3)


def test_declared_content_length_over_the_cap_is_refused(fake_llm: FakeLLMServer) -> None:
    fake_llm.default = Scripted(raw_body=_completion("x" * 5000))
    planner = _planner(fake_llm.url, max_response_bytes=1000)
    assert planner.plan(make_obs()) is None
    assert planner.last_error is not None and "exceeds 1000 bytes" in planner.last_error


@pytest.mark.parametrize(
    ("raw", "reason"),
    [
        (b'{"choices": {"0": {"message": {"content": "x"}}}}', "'choices' is a dict"),
        (b'{"choices": "LVel"}', "'choices' is a str"),
        (b'{"id": 1}', "'choices' is missing"),
        (b"[1, 2]", "body is a JSON list"),
        (b'{"choices": [42]}', "no choices[0].message"),
        (b'{"choices": [{"message": {"content": null}}]}', "no text content"),
        (b"\xff\xfe not json", "not JSON"),
    ],
)
def test_malformed_bodies_have_clear_errors(
    fake_llm: FakeLLMServer, raw: bytes, reason: str
) -> None:
    fake_llm.default = Scripted(raw_body=raw)
    planner = _planner(fake_llm.url, max_retries=2)
    assert planner.plan(make_obs()) is None
    assert planner.last_error is not None and reason in planner.last_error
    assert "no reply within" not in planner.last_error
    assert len(fake_llm.requests) == 1 and planner.stats.malformed == 1


def test_token_usage_is_recorded(fake_llm: FakeLLMServer) -> None:
    fake_llm.push(
        Scripted(usage={"prompt_tokens": 788, "completion_tokens": 40, "total_tokens": 828}),
        Scripted(
            content="nope",
            usage={"prompt_tokens": 790, "completion_tokens": 12, "total_tokens": 802},
        ),
    )
    planner = _planner(fake_llm.url)
    assert planner.plan(make_obs()) is not None
    assert planner.last_usage == {
        "prompt_tokens": 788,
        "completion_tokens": 40,
        "total_tokens": 828,
    }
    assert planner.plan(make_obs()) is None
    s = planner.stats
    assert (s.prompt_tokens, s.completion_tokens) == (788 + 790, 40 + 12)
    assert (s.calls, s.requests, s.plans, s.parse_failures) == (2, 2, 1, 1)
    assert s.as_dict()["prompt_tokens"] == 1578


def test_no_authorization_header_without_a_key(fake_llm: FakeLLMServer) -> None:
    assert _planner(fake_llm.url).plan(make_obs()) is not None
    assert "authorization" not in fake_llm.requests[0].headers


@pytest.mark.parametrize("url", ["ftp://x/v1", "127.0.0.1:8080/v1", "http:///v1", "http://h:x/v1"])
def test_bad_base_url_is_refused(url: str) -> None:
    with pytest.raises(ValueError, match="base_url"):
        OpenAIPlanner(base_url=url)


def test_parse_plan_json_round_trip() -> None:
    rng = np.random.default_rng(0)
    for n in (1, 2, 7):
        plan = rng.normal(size=(n, 2))
        np.testing.assert_array_equal(parse_plan_json(format_plan_json(plan), n), plan)


def test_parse_plan_json_rejects_numbers_no_float_holds() -> None:
    # A JSON integer of 400 digits fits in a horizon-1 reply (max_reply_chars(1) = 640);
    # float() raises OverflowError on it, which must surface as a PlanParseError like the
    # float literal 1e400 (which json reads as inf).
    big = "1" + "0" * 400
    for text in (f'{{"LVel": [{big}], "AVel": [0]}}', '{"LVel": [0.1], "AVel": [-1e400]}'):
        assert len(text) <= max_reply_chars(1)
        with pytest.raises(PlanParseError, match="element 0 overflows to -?inf"):
            parse_plan_json(text, 1)


def _schema_following_reply(body: Any) -> str:
    """A well-behaved structured-output server: a slow, straight plan of the schema's size."""
    fmt = body["response_format"]
    schema = fmt["json_schema"]["schema"] if fmt["type"] == "json_schema" else fmt["schema"]
    n = schema["properties"]["LVel"]["minItems"]
    v = schema["properties"]["LVel"]["items"]["minimum"]
    return json.dumps({"LVel": [v] * n, "AVel": [0.0] * n})


@pytest.mark.parametrize("response_format", ["json_schema", "json_object"])
def test_the_opt_in_closed_loop_passes_against_the_fake_server(
    fake_llm: FakeLLMServer, response_format: str
) -> None:
    # The body of `pytest -m llm`, against a server that follows the schema: so the opt-in
    # test is known to work before anyone points it at a real model.
    from .test_llm_server import Server, run_closed_loop

    fake_llm.default = Scripted(respond=_schema_following_reply)
    server = Server("fake", "json", response_format, timeout=5.0, min_parse=1.0)
    report = run_closed_loop(fake_llm.url, "cubic", server, steps=20)
    assert report["plans"] == report["calls"] == 2
    assert len(fake_llm.requests) == 2
    body = fake_llm.requests[0].body
    assert body["max_tokens"] == default_max_tokens(3 + 9)  # horizon + L - 1 (compensated)
    assert report["statuses"].get("backup", 0) == 10  # the first plan arrives at step 10


def test_every_call_ends_in_exactly_one_counted_outcome(
    fake_llm: FakeLLMServer, closed_port_url: str
) -> None:
    fake_llm.push(
        Scripted(),  # a plan
        Scripted(content="prose"),  # parse failure
        Scripted(status=500),  # HTTP error (no retries)
        Scripted(raw_body=b'{"choices": {}}'),  # malformed
        Scripted(raw_body=_completion("x" * 200_000)),  # too large
        Scripted(delay=5.0),  # timeout
        Scripted(raw_body=b"{}", headers={"Content-Encoding": "br"}),  # malformed encoding
    )
    planner = _planner(fake_llm.url, timeout=0.5, max_retries=0)
    for _ in range(7):
        planner.plan(make_obs())
    s = planner.stats
    outcome = {
        k: getattr(s, k)
        for k in (
            "plans",
            "parse_failures",
            "timeouts",
            "http_errors",
            "connection_errors",
            "malformed",
            "too_large",
            "busy",
        )
    }
    assert outcome == {
        "plans": 1,
        "parse_failures": 1,
        "timeouts": 1,
        "http_errors": 1,
        "connection_errors": 0,
        "malformed": 2,
        "too_large": 1,
        "busy": 0,
    }
    assert sum(outcome.values()) == s.calls == 7
    refused = _planner(closed_port_url, max_retries=1, backoff=0.01)
    refused.plan(make_obs())
    assert refused.stats.connection_errors == 1 and refused.stats.requests == 2
