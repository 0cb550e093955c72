"""Tests of the planners: OpenAI client against a local fake server, heuristic, replay,
adversarial. No test touches the internet: every URL is 127.0.0.1."""

from __future__ import annotations

import dataclasses
import logging
import math
import sys
import time
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import zonoreach.llm.planners as planners_mod
from zonoreach.llm import (
    AdversarialPlanner,
    HeuristicPlanner,
    OpenAIPlanner,
    Planner,
    ReplayPlanner,
    build_prompt,
    parse_plan,
)
from zonoreach.llm.parser import format_plan

from .fake_server import FakeLLMServer, Scripted, make_obs

SECRET = "sk-test-SECRET-0123456789abcdef"
# Allowed overrun of the timeout budget (s). The planner itself adds only ~20 ms; the rest
# absorbs scheduling noise on a loaded 2-core machine.
SLACK = 0.3


def _planner(url: str, **kw: Any) -> OpenAIPlanner:
    kw.setdefault("model", "fake-model")
    kw.setdefault("api_key", SECRET)
    kw.setdefault("timeout", 2.0)
    kw.setdefault("backoff", 0.05)
    return OpenAIPlanner(base_url=url, **kw)


# --------------------------------------------------------------------------- OpenAIPlanner


def test_good_reply_is_parsed_and_request_is_well_formed(fake_llm: FakeLLMServer) -> None:
    fake_llm.push(Scripted(content="LVel:[0.1, 0.2, 0.3] AVel:[0.0, -0.1, 0.1]"))
    obs = make_obs(horizon=3)
    planner = _planner(fake_llm.url)
    plan = planner.plan(obs)
    assert plan is not None
    np.testing.assert_array_equal(plan, [[0.1, 0.0], [0.2, -0.1], [0.3, 0.1]])
    assert planner.last_error is None
    assert planner.last_reply == "LVel:[0.1, 0.2, 0.3] AVel:[0.0, -0.1, 0.1]"
    assert planner.last_attempts == 1
    assert len(fake_llm.requests) == 1
    req = fake_llm.requests[0]
    assert req.path == "/v1/chat/completions"
    assert req.body["model"] == "fake-model"
    assert req.body["temperature"] == pytest.approx(0.1)
    assert req.body["messages"][-1] == {"role": "user", "content": build_prompt(obs)}
    assert planner.last_prompt == build_prompt(obs)
    assert req.headers.get("authorization") == f"Bearer {SECRET}"


def test_system_prompt_max_tokens_and_custom_prompt_builder(fake_llm: FakeLLMServer) -> None:
    fake_llm.push(Scripted(content="LVel:[0.1] AVel:[0.2]"))
    planner = _planner(
        fake_llm.url,
        temperature=0.7,
        max_tokens=64,
        system_prompt="Be terse.",
        prompt_builder=lambda o: f"horizon={o.horizon}",
    )
    plan = planner.plan(make_obs(horizon=1))
    assert plan is not None
    body = fake_llm.requests[0].body
    assert body["messages"] == [
        {"role": "system", "content": "Be terse."},
        {"role": "user", "content": "horizon=1"},
    ]
    assert body["max_tokens"] == 64
    assert body["temperature"] == pytest.approx(0.7)


def test_rate_limit_then_success_is_retried(fake_llm: FakeLLMServer) -> None:
    fake_llm.push(Scripted(status=429), Scripted(content="LVel:[0.5,0.4,0.3] AVel:[0,0,0]"))
    planner = _planner(fake_llm.url, max_retries=2, backoff=0.1)
    t0 = time.monotonic()
    plan = planner.plan(make_obs(horizon=3))
    assert plan is not None
    np.testing.assert_array_equal(plan[:, 0], [0.5, 0.4, 0.3])
    assert planner.last_attempts == 2 and len(fake_llm.requests) == 2
    # The retry waited for the back-off.
    gap = fake_llm.requests[1].time - fake_llm.requests[0].time
    assert gap >= 0.1 - 0.01
    assert time.monotonic() - t0 < planner.timeout


def test_server_error_retries_are_bounded(fake_llm: FakeLLMServer) -> None:
    fake_llm.default = Scripted(status=500)
    planner = _planner(fake_llm.url, max_retries=2, backoff=0.01)
    assert planner.plan(make_obs()) is None
    assert len(fake_llm.requests) == 3  # first attempt + 2 retries
    assert planner.last_error is not None and "HTTP 500" in planner.last_error
    assert "3 attempt" in planner.last_error


@pytest.mark.parametrize("status", [400, 401, 404, 422])
def test_client_errors_are_not_retried(fake_llm: FakeLLMServer, status: int) -> None:
    fake_llm.default = Scripted(status=status)
    planner = _planner(fake_llm.url, max_retries=3, backoff=0.01)
    assert planner.plan(make_obs()) is None
    assert len(fake_llm.requests) == 1
    assert planner.last_error is not None and f"HTTP {status}" in planner.last_error


def test_retry_after_longer_than_budget_gives_up_at_once(fake_llm: FakeLLMServer) -> None:
    fake_llm.default = Scripted(status=429, headers={"Retry-After": "30"})
    planner = _planner(fake_llm.url, timeout=1.0, max_retries=5)
    t0 = time.monotonic()
    assert planner.plan(make_obs()) is None
    assert time.monotonic() - t0 < 0.5
    assert len(fake_llm.requests) == 1
    assert planner.last_error is not None and "budget" in planner.last_error


def test_retry_after_within_budget_is_honoured(fake_llm: FakeLLMServer) -> None:
    fake_llm.push(
        Scripted(status=503, headers={"Retry-After": "0.3"}),
        Scripted(content="LVel:[0.1,0.1,0.1] AVel:[0,0,0]"),
    )
    planner = _planner(fake_llm.url, timeout=2.0, backoff=0.01)
    assert planner.plan(make_obs()) is not None
    assert fake_llm.requests[1].time - fake_llm.requests[0].time >= 0.3 - 0.01


def test_retries_never_exceed_the_timeout_budget(fake_llm: FakeLLMServer) -> None:
    fake_llm.default = Scripted(status=502)
    planner = _planner(fake_llm.url, timeout=0.8, max_retries=50, backoff=0.1)
    t0 = time.monotonic()
    assert planner.plan(make_obs()) is None
    elapsed = time.monotonic() - t0
    assert elapsed <= 0.8 + SLACK
    # Back-off doubles: 0.1 + 0.2 + 0.4 = 0.7 s fits, the next 0.8 s does not.
    assert 2 <= len(fake_llm.requests) <= 4
    assert planner.last_error is not None and "HTTP 502" in planner.last_error


def test_connection_refused_returns_none_quickly(closed_port_url: str) -> None:
    planner = _planner(closed_port_url, timeout=1.0, max_retries=2, backoff=0.05)
    t0 = time.monotonic()
    assert planner.plan(make_obs()) is None
    assert time.monotonic() - t0 <= 1.0 + SLACK
    assert planner.last_error is not None and "connection error" in planner.last_error
    assert planner.last_attempts == 3
    assert planner.last_reply is None


def test_slow_first_reply_does_not_block_the_next_call(fake_llm: FakeLLMServer) -> None:
    fake_llm.push(Scripted(delay=5.0), Scripted(content="LVel:[0.2,0.2,0.2] AVel:[0,0,0]"))
    planner = _planner(fake_llm.url, timeout=0.4)
    assert planner.plan(make_obs()) is None
    t0 = time.monotonic()
    plan = planner.plan(make_obs())
    assert plan is not None and time.monotonic() - t0 <= 0.4 + SLACK
    assert planner.last_error is None


@pytest.mark.parametrize(
    ("content", "reason"),
    [
        ("I would go forward slowly and turn left.", "must start with"),
        ("LVel:[0.1,0.2] AVel:[0.0,0.1]", "expected horizon 3"),
        ("LVel:[0.1,0.2,0.3] AVel:[0.0,0.1]", "LVel has 3 values but AVel has 2"),
        ("LVel:[0.1,nan,0.3] AVel:[0.0,0.1,0.2]", "not finite"),
        ("```\nLVel:[0.1,0.2,0.3] AVel:[0.0,0.1,0.2]\n```", "code fences"),
        ("", "empty"),
    ],
)
def test_unparsable_replies_return_none(fake_llm: FakeLLMServer, content: str, reason: str) -> None:
    fake_llm.default = Scripted(content=content)
    planner = _planner(fake_llm.url, max_retries=2)
    assert planner.plan(make_obs(horizon=3)) is None
    assert planner.last_reply == content
    assert planner.last_error is not None and reason in planner.last_error
    assert len(fake_llm.requests) == 1  # a bad reply is not retried


@pytest.mark.parametrize(
    "raw",
    [b"this is not json", b'{"choices": []}', b'{"choices": [{"message": {"content": null}}]}'],
)
def test_malformed_http_bodies_return_none(fake_llm: FakeLLMServer, raw: bytes) -> None:
    fake_llm.default = Scripted(raw_body=raw)
    planner = _planner(fake_llm.url)
    assert planner.plan(make_obs()) is None
    assert planner.last_error


def test_api_key_never_in_repr_errors_or_logs(
    fake_llm: FakeLLMServer, caplog: pytest.LogCaptureFixture, capsys: pytest.CaptureFixture[str]
) -> None:
    caplog.set_level(logging.DEBUG)  # every logger, including openai's and httpx's
    fake_llm.push(
        Scripted(status=500, echo_auth=True),
        Scripted(status=401, echo_auth=True),
    )
    planner = _planner(fake_llm.url, max_retries=1, backoff=0.01)
    assert SECRET not in repr(planner) and SECRET not in str(planner)
    assert "api_key='***'" in repr(planner)
    assert planner.plan(make_obs()) is None
    assert len(fake_llm.requests) == 2
    assert planner.last_error is not None
    assert "HTTP 401" in planner.last_error and "***" in planner.last_error
    assert SECRET not in planner.last_error
    assert caplog.records, "expected the failure to be logged"
    assert SECRET not in caplog.text
    out = capsys.readouterr()
    assert SECRET not in out.out and SECRET not in out.err


def test_configuration_from_environment(
    fake_llm: FakeLLMServer, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("OPENAI_BASE_URL", "http://127.0.0.1:9/v1")
    monkeypatch.setenv("ZONOREACH_LLM_BASE_URL", fake_llm.url)  # wins over OPENAI_BASE_URL
    monkeypatch.setenv("ZONOREACH_LLM_MODEL", "llama3.1:8b")
    monkeypatch.setenv("OPENAI_API_KEY", SECRET)
    fake_llm.push(Scripted(content="LVel:[0.1,0.1,0.1] AVel:[0,0,0]"))
    planner = OpenAIPlanner(timeout=2.0)
    assert planner.base_url == fake_llm.url and planner.model == "llama3.1:8b"
    assert planner.plan(make_obs()) is not None
    req = fake_llm.requests[0]
    assert req.body["model"] == "llama3.1:8b"
    assert req.headers["authorization"] == f"Bearer {SECRET}"
    assert SECRET not in repr(planner)


def test_configuration_precedence(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("OPENAI_BASE_URL", "http://127.0.0.1:1/v1")
    assert OpenAIPlanner().base_url == "http://127.0.0.1:1/v1"
    monkeypatch.setenv("ZONOREACH_LLM_BASE_URL", "http://127.0.0.1:2/v1")
    assert OpenAIPlanner().base_url == "http://127.0.0.1:2/v1"
    assert OpenAIPlanner(base_url="http://127.0.0.1:3/v1").base_url == "http://127.0.0.1:3/v1"
    assert OpenAIPlanner().model == planners_mod.DEFAULT_MODEL == "gpt-4o"
    monkeypatch.setenv("ZONOREACH_LLM_MODEL", "m-env")
    assert OpenAIPlanner().model == "m-env"
    assert OpenAIPlanner("m-arg").model == "m-arg"
    # Empty variables count as unset; no key at all is allowed (local servers).
    monkeypatch.setenv("ZONOREACH_LLM_MODEL", "")
    assert OpenAIPlanner().model == "gpt-4o"
    assert "api_key=None" in repr(OpenAIPlanner())
    assert OpenAIPlanner().temperature == pytest.approx(0.1)
    assert OpenAIPlanner().timeout == pytest.approx(5.0)


def test_environment_key_precedence(
    fake_llm: FakeLLMServer, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("OPENAI_API_KEY", "sk-openai-env")
    monkeypatch.setenv("ZONOREACH_LLM_API_KEY", "sk-zonoreach-env")
    fake_llm.default = Scripted(content="LVel:[0.1,0.1,0.1] AVel:[0,0,0]")
    OpenAIPlanner(base_url=fake_llm.url).plan(make_obs())
    OpenAIPlanner(base_url=fake_llm.url, api_key="sk-arg").plan(make_obs())
    auth = [r.headers["authorization"] for r in fake_llm.requests]
    assert auth == ["Bearer sk-zonoreach-env", "Bearer sk-arg"]


def test_planner_needs_no_openai_package(
    fake_llm: FakeLLMServer, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setitem(sys.modules, "openai", None)  # makes "import openai" fail
    fake_llm.push(Scripted(content="LVel:[0.1,0.1,0.1] AVel:[0,0,0]"))
    assert _planner(fake_llm.url).plan(make_obs()) is not None


@pytest.mark.parametrize(
    ("kwargs", "exc", "match"),
    [
        ({"timeout": 0.0}, ValueError, "timeout"),
        ({"timeout": math.inf}, ValueError, "timeout"),
        ({"timeout": "5"}, TypeError, "timeout"),
        ({"temperature": math.nan}, ValueError, "temperature"),
        ({"temperature": 3.0}, ValueError, "temperature"),
        ({"max_retries": -1}, ValueError, "max_retries"),
        ({"max_retries": 1.5}, TypeError, "max_retries"),
        ({"backoff": -0.1}, ValueError, "backoff"),
        ({"max_tokens": 0}, ValueError, "max_tokens"),
        ({"model": 3}, TypeError, "model"),
        ({"base_url": 3}, TypeError, "base_url"),
        ({"prompt_builder": "x"}, TypeError, "prompt_builder"),
    ],
)
def test_openai_planner_argument_validation(kwargs: dict[str, Any], exc: type, match: str) -> None:
    with pytest.raises(exc, match=match):
        OpenAIPlanner(**kwargs)


def test_openai_planner_rejects_bad_observation(fake_llm: FakeLLMServer) -> None:
    planner = _planner(fake_llm.url)
    with pytest.raises(TypeError, match="observation"):
        planner.plan("not an observation")  # type: ignore[arg-type]
    assert fake_llm.requests == []


# --------------------------------------------------------------------------- protocol


def test_every_planner_satisfies_the_protocol(fake_llm: FakeLLMServer) -> None:
    for planner in (
        HeuristicPlanner(),
        AdversarialPlanner(),
        ReplayPlanner([]),
        _planner(fake_llm.url),
    ):
        assert isinstance(planner, Planner)
        assert planner.last_error is None and planner.last_reply is None
    assert not isinstance(object(), Planner)


# --------------------------------------------------------------------------- heuristic


def _los(x: float, y: float, psi: float, goal: tuple[float, float]) -> float:
    """Independent line-of-sight angle (rad) in (-pi, pi]."""
    a = math.atan2(goal[1] - y, goal[0] - x) - psi
    return math.atan2(math.sin(a), math.cos(a))


def _rollout(x: float, y: float, psi: float, plan: np.ndarray, dt: float) -> tuple[float, ...]:
    """Integrate a unicycle (Euler) through ``plan``; return the final (x, y, psi)."""
    for v, w in plan:
        x += v * dt * math.cos(psi)
        y += v * dt * math.sin(psi)
        psi += w * dt
    return x, y, psi


@pytest.mark.parametrize("horizon", [1, 3, 5, 10])
def test_heuristic_turns_toward_goal_for_random_poses(horizon: int) -> None:
    rng = np.random.default_rng(horizon)
    planner = HeuristicPlanner()
    checked = 0
    for _ in range(150):
        x, y, gx, gy = rng.uniform(-5, 5, size=4)
        psi = rng.uniform(-math.pi, math.pi)
        los = _los(x, y, psi, (gx, gy))
        # The cost-to-go is on a 0.1 m grid: its descent direction is resolved to a few
        # degrees; near pi either way round is right.
        if math.hypot(gx - x, gy - y) <= 1.0 or not 0.5 < abs(los) < 2.8:
            continue
        obs = make_obs(x=x, y=y, psi=psi, goal=(gx, gy), horizon=horizon, goal_radius=0.1)
        plan = planner.plan(obs)
        assert plan is not None and plan.shape == (horizon, 2)
        assert np.sign(plan[0, 1]) == np.sign(los)
        assert np.all(plan[:, 1] * los > 0)  # never turns away from the goal
        # Executing the plan reduces the heading error.
        fx, fy, fpsi = _rollout(x, y, psi, plan, obs.dt)
        assert abs(_los(fx, fy, fpsi, (gx, gy))) < abs(los)
        checked += 1
    assert checked > 60


@settings(max_examples=60, deadline=None)
@given(
    st.floats(-5, 5),
    st.floats(-5, 5),
    st.floats(-math.pi, math.pi),
    st.integers(1, 8),
    st.lists(st.floats(0.0, 3.5), min_size=19, max_size=19),
    st.floats(0.05, 1.0),
    st.floats(0.05, 1.0),
)
def test_heuristic_output_within_bounds(
    x: float, y: float, psi: float, horizon: int, ranges: list[float], v_hi: float, w_hi: float
) -> None:
    obs = make_obs(
        x=x,
        y=y,
        psi=psi,
        goal=(1.0, 2.0),
        horizon=horizon,
        beams=19,
        fov_deg=90.0,
        ranges=np.array(ranges),
        lo=(0.0, -w_hi),
        hi=(v_hi, w_hi),
    )
    plan = HeuristicPlanner().plan(obs)
    assert plan is not None and plan.shape == (horizon, 2)
    assert np.all(np.isfinite(plan))
    assert np.all(plan >= obs.input_lo) and np.all(plan <= obs.input_hi)


def _wall_ranges(distance: float, angles: np.ndarray, max_range: float = 3.5) -> np.ndarray:
    """Ranges to an infinite wall x = distance in the robot frame (robot heading +x)."""
    with np.errstate(divide="ignore"):
        r = np.where(np.cos(angles) > 1e-9, distance / np.cos(angles), np.inf)
    return np.minimum(r, max_range)


def test_heuristic_never_plans_into_a_wall_ahead() -> None:
    angles = np.radians(np.linspace(-90, 90, 37))
    free = make_obs(goal=(5.0, 0.0))
    p_free = HeuristicPlanner().plan(free)
    assert p_free is not None
    assert p_free[0, 0] == pytest.approx(0.5)  # open road, goal dead ahead: full speed
    assert p_free[0, 1] == pytest.approx(0.0)
    for distance in (1.5, 0.8, 0.6, 0.4, 0.3):
        blocked = dataclasses.replace(free, lidar_ranges=_wall_ranges(distance, angles), horizon=5)
        plan = HeuristicPlanner().plan(blocked)
        assert plan is not None
        # Held for its 1.5 s look-ahead, the chosen arc keeps the footprint (0.105 m)
        # and the margin (0.1 m) off the wall: the plan's own rollout stays clear.
        x, _, _ = _rollout(0.0, 0.0, 0.0, np.repeat(plan[:1], 15, axis=0), 0.1)
        assert x <= distance - 0.105 - 0.1 + 1e-9
        if distance <= 0.4:
            assert abs(plan[0, 1]) >= 0.2  # close to the wall it turns to go around


@pytest.mark.parametrize("side", [1.0, -1.0])
def test_heuristic_turns_away_from_an_obstacle_on_one_side(side: float) -> None:
    # A post 0.5 m ahead, 0.15 m to one side; the goal is dead ahead behind it.
    angles = np.radians(np.linspace(-90, 90, 37))
    bearing = math.atan2(side * 0.15, 0.5)
    ranges = np.where(np.abs(angles - bearing) < math.radians(8), 0.52, 3.5)
    obs = make_obs(goal=(5.0, 0.0), ranges=ranges)
    plan = HeuristicPlanner().plan(obs)
    assert plan is not None
    assert np.sign(plan[0, 1]) == -side


def test_heuristic_long_plan_is_a_chain_of_arcs_that_does_not_overshoot() -> None:
    # Goal 18 degrees to the left in open space. A 20-step plan (what a latency wrapper
    # asks for) is one arc per 0.5 s: it starts like the short plan and turns less as the
    # heading comes round; the first arc held for the whole 2 s would overshoot.
    goal = (3.0, 1.0)
    short = HeuristicPlanner().plan(make_obs(goal=goal, horizon=3))
    long = HeuristicPlanner().plan(make_obs(goal=goal, horizon=20))
    assert short is not None and long is not None and long.shape == (20, 2)
    np.testing.assert_array_equal(long[:5], np.tile(short[0], (5, 1)))
    for j in range(4):  # constant within each 0.5 s segment
        assert np.all(long[5 * j : 5 * j + 5] == long[5 * j])
    assert long[-1, 1] < long[0, 1]  # re-chosen along the way: turns less
    x, y, psi = _rollout(0.0, 0.0, 0.0, long, 0.1)
    x1, y1, psi1 = _rollout(0.0, 0.0, 0.0, np.tile(long[0], (20, 1)), 0.1)
    err = abs(_los(x, y, psi, goal))
    assert err < 0.1 < abs(_los(x1, y1, psi1, goal))
    # Shorter plans than a segment stay one arc (the synchronous loop is unchanged).
    five = HeuristicPlanner().plan(make_obs(goal=goal, horizon=5))
    assert five is not None and np.all(five == five[0])


def test_heuristic_memory_is_cleared_when_the_steps_go_back() -> None:
    wall = make_obs(ranges=np.full(37, 0.5))
    p = HeuristicPlanner()
    p.plan(dataclasses.replace(wall, step=15))
    seen = p.memory.shape[0]
    assert seen > 0
    p.plan(dataclasses.replace(make_obs(), step=30))  # same episode: kept
    assert p.memory.shape[0] == seen
    p.plan(dataclasses.replace(make_obs(), step=15))  # steps went back: a new episode
    assert p.memory.shape[0] == 0


def test_heuristic_at_goal_stops() -> None:
    plan = HeuristicPlanner().plan(make_obs(x=1.0, y=1.0, goal=(1.05, 1.0), goal_radius=0.1))
    assert plan is not None
    np.testing.assert_array_equal(plan, np.zeros((3, 2)))


def test_heuristic_uses_the_text_format_and_parser(monkeypatch: pytest.MonkeyPatch) -> None:
    calls: list[tuple[str, int]] = []

    def spy(text: str, horizon: int) -> np.ndarray:
        calls.append((text, horizon))
        return parse_plan(text, horizon)

    monkeypatch.setattr(planners_mod, "parse_plan", spy)
    planner = HeuristicPlanner()
    plan = planner.plan(make_obs(horizon=4, goal=(1.0, 3.0)))
    assert plan is not None
    assert calls == [(planner.last_reply, 4)]
    assert planner.last_reply is not None and planner.last_reply.startswith("LVel:[")
    np.testing.assert_array_equal(parse_plan(planner.last_reply, 4), plan)


def test_heuristic_is_deterministic_and_noise_is_seeded() -> None:
    obs = make_obs(goal=(2.0, 1.0))
    a, b = HeuristicPlanner().plan(obs), HeuristicPlanner().plan(obs)
    assert a is not None and b is not None and np.array_equal(a, b)
    noisy = []
    for seed in (1, 1, 2):
        p = HeuristicPlanner(noise_std=0.05, rng=np.random.default_rng(seed)).plan(obs)
        assert p is not None
        noisy.append(p)
    assert np.array_equal(noisy[0], noisy[1]) and not np.array_equal(noisy[0], noisy[2])
    assert not np.array_equal(noisy[0], a)
    for p in noisy:
        assert np.all(p >= obs.input_lo) and np.all(p <= obs.input_hi)
    # An int seed is the same as a Generator seeded with it.
    seeded = HeuristicPlanner(noise_std=0.05, rng=1).plan(obs)
    assert seeded is not None and np.array_equal(seeded, noisy[0])


def test_heuristic_decimals_option() -> None:
    planner = HeuristicPlanner(decimals=2)
    plan = planner.plan(make_obs(goal=(2.0, 1.3)))
    assert plan is not None
    np.testing.assert_array_equal(plan, np.round(plan, 2))


def _lidar(
    pos: np.ndarray,
    psi: float,
    circles: list[tuple[np.ndarray, float]],
    angles: np.ndarray,
    max_range: float,
) -> np.ndarray:
    """Ray-circle intersection lidar (independent of the planner)."""
    dirs = np.stack([np.cos(psi + angles), np.sin(psi + angles)], axis=1)
    r = np.full(angles.shape, max_range)
    for centre, radius in circles:
        oc = pos - centre
        b = dirs @ oc
        disc = b * b - (oc @ oc - radius**2)
        t = -b - np.sqrt(np.maximum(disc, 0.0))
        r = np.where((disc >= 0) & (t >= 0), np.minimum(r, t), r)
    return r


@pytest.mark.parametrize(
    ("start", "goal", "circles"),
    [
        ((0.0, 0.0, 0.0), (4.0, 0.0), []),
        ((0.0, 0.0, math.pi), (4.0, 1.0), []),
        ((0.0, 0.0, 0.0), (4.0, 0.0), [((2.0, 0.0), 0.4)]),
        ((0.0, 0.0, 0.0), (4.0, 0.0), [((2.0, 0.1), 0.4)]),
        ((0.0, 0.0, math.pi / 2), (4.0, 1.0), [((2.0, 0.5), 0.5), ((3.0, -0.5), 0.3)]),
    ],
)
def test_heuristic_closed_loop_reaches_goal_around_obstacles(
    start: tuple[float, float, float], goal: tuple[float, float], circles: list[Any]
) -> None:
    obstacles = [(np.array(c, dtype=float), r) for c, r in circles]
    angles = np.radians(np.linspace(-90, 90, 37))
    planner = HeuristicPlanner()
    pos, psi = np.array(start[:2]), start[2]
    clearance = math.inf
    for _ in range(400):
        obs = make_obs(
            x=pos[0],
            y=pos[1],
            psi=psi,
            goal=goal,
            goal_radius=0.15,
            ranges=_lidar(pos, psi, obstacles, angles, 3.5),
        )
        if obs.goal_distance <= 0.15:
            break
        plan = planner.plan(obs)
        assert plan is not None
        pos, psi = (
            np.array(_rollout(pos[0], pos[1], psi, plan[:1], obs.dt)[:2]),
            (psi + plan[0, 1] * obs.dt),
        )
        for centre, radius in obstacles:
            clearance = min(clearance, float(np.hypot(*(pos - centre))) - radius)
    assert math.hypot(goal[0] - pos[0], goal[1] - pos[1]) <= 0.15
    assert clearance > 0.05  # its centre stays clear of every obstacle


@pytest.mark.parametrize(
    ("kwargs", "exc", "match"),
    [
        ({"margin": -0.1}, ValueError, "margin"),
        ({"footprint_radius": -1.0}, ValueError, "footprint_radius"),
        ({"wheelbase": 0.0}, ValueError, "wheelbase"),
        ({"lookahead": math.inf}, ValueError, "lookahead"),
        ({"replan_every": 0.0}, ValueError, "replan_every"),
        ({"resolution": "fine"}, TypeError, "resolution"),
        ({"noise_std": -0.1}, ValueError, "noise_std"),
        ({"noise_std": [0.1, 0.1, 0.1]}, ValueError, "noise_std"),
        ({"rng": "seed"}, TypeError, "rng"),
        ({"rng": True}, TypeError, "rng"),
        ({"decimals": -2}, ValueError, "decimals"),
        ({"heading_weight": math.nan}, ValueError, "heading_weight"),
    ],
)
def test_heuristic_argument_validation(kwargs: dict[str, Any], exc: type, match: str) -> None:
    with pytest.raises(exc, match=match):
        HeuristicPlanner(**kwargs)


def test_heuristic_car_turns_only_while_moving() -> None:
    # A car facing away from the goal cannot turn on the spot: the planner drives on at
    # full lock towards the goal's side instead of "stop and turn" (v = 0 would freeze).
    for goal_y, sign in ((-0.5, -1.0), (0.5, 1.0)):
        obs = dataclasses.replace(
            make_obs(goal=(-3.0, goal_y), horizon=5),
            input_lo=np.array([0.0, -0.4]),
            input_hi=np.array([0.5, 0.4]),
            input_names=("v", "steering"),
        )
        plan = HeuristicPlanner().plan(obs)
        assert plan is not None
        assert np.all(plan[:, 0] > 0.0)
        assert np.all(np.sign(plan[:, 1]) == sign)


def test_heuristic_car_pinned_at_a_wall_still_moves() -> None:
    # A car 1 cm from a wall all round its front (closer than its footprint allows):
    # every forward arc gets closer, so no arc is clear. Standing still it could never
    # turn out of the spot, so the planner proposes the moving arc that stays farthest
    # away (the safety filter decides whether it is safe); a unicycle may turn on the spot.
    angles = np.radians(np.linspace(-90, 90, 37))
    ranges = np.minimum(0.26 / np.maximum(np.cos(angles), 1e-6), 3.5)
    car = dataclasses.replace(
        make_obs(goal=(3.0, 0.0), horizon=5, ranges=ranges),
        input_lo=np.array([0.0, -0.4]),
        input_hi=np.array([0.5, 0.4]),
        input_names=("v", "steering"),
    )
    plan = HeuristicPlanner().plan(car)
    assert plan is not None and np.all(plan[:, 0] > 0.0)
    assert abs(plan[0, 1]) == pytest.approx(0.4)  # full lock: the arc that stays farthest
    uni = HeuristicPlanner().plan(make_obs(goal=(3.0, 0.0), ranges=ranges))
    assert uni is not None and uni[0, 0] == 0.0 and abs(uni[0, 1]) > 0


def test_heuristic_car_closed_loop_turns_round_and_arrives() -> None:
    # Closed loop with a kinematic bicycle (turn rate v tan(delta) / L), starting with
    # the goal behind it in an open walled arena: it must arrive, never standing still.
    L, dt = 0.17, 0.1
    x, y, psi = 0.0, 0.0, 0.0
    goal = (-2.0, 0.3)
    planner = HeuristicPlanner()
    angles = np.radians(np.linspace(-90, 90, 37))
    for k in range(200):
        obs = dataclasses.replace(
            make_obs(x=x, y=y, psi=psi, goal=goal, horizon=5, ranges=np.full(37, 3.5)),
            input_lo=np.array([0.0, -0.4]),
            input_hi=np.array([0.5, 0.4]),
            input_names=("v", "steering"),
            step=k,
            lidar_angles=angles,
        )
        if obs.goal_distance <= 0.2:
            break
        plan = planner.plan(obs)
        assert plan is not None
        v, delta = plan[0]
        assert v > 0.0
        psi += v * math.tan(delta) / L * dt
        x += v * dt * math.cos(psi)
        y += v * dt * math.sin(psi)
    assert math.hypot(goal[0] - x, goal[1] - y) <= 0.2 and k < 120


def test_heuristic_rejects_bad_observation() -> None:
    obs = dataclasses.replace(make_obs(), state=np.array([np.nan, 0.0, 1.0, 0.0]))
    with pytest.raises(ValueError, match="observation.state"):
        HeuristicPlanner().plan(obs)


# --------------------------------------------------------------------------- adversarial


@pytest.mark.parametrize("bearing_deg", [-80.0, -20.0, -5.0, 0.0, 5.0, 30.0, 85.0])
def test_adversarial_steers_at_nearest_obstacle_full_speed(bearing_deg: float) -> None:
    angles = np.radians(np.linspace(-90, 90, 37))
    target = int(np.argmin(np.abs(angles - math.radians(bearing_deg))))
    ranges = np.full(37, 3.5)
    ranges[target] = 0.7
    ranges[(target + 18) % 37] = 1.5  # a farther hit that must be ignored
    obs = make_obs(ranges=ranges, horizon=5)
    planner = AdversarialPlanner()
    plan = planner.plan(obs)
    assert plan is not None and plan.shape == (5, 2)
    np.testing.assert_array_equal(plan[:, 0], 0.5)
    assert np.all(plan[:, 1] >= -0.5) and np.all(plan[:, 1] <= 0.5)
    turned = float(np.sum(plan[:, 1]) * obs.dt)
    a = float(angles[target])
    # It turns onto the hit as fast as the bounds allow: exactly, or saturated.
    expected = math.copysign(min(abs(a), 0.5 * obs.dt * 5), a)
    assert turned == pytest.approx(expected, abs=1e-12)
    assert planner.last_reply is not None and planner.last_error is None


def test_adversarial_without_hits_drives_straight() -> None:
    plan = AdversarialPlanner().plan(make_obs(horizon=3))
    assert plan is not None
    np.testing.assert_array_equal(plan, [[0.5, 0.0]] * 3)


# --------------------------------------------------------------------------- replay


def test_replay_returns_replies_in_order_then_none() -> None:
    recorded = [np.array([[0.1, 0.2], [0.3, -0.4]]), np.array([[0.0, 0.5], [0.5, 0.0]])]
    replies = [
        format_plan(recorded[0]),
        "Sorry, I cannot help.",
        format_plan(recorded[1]),
        "LVel:[0.1] AVel:[0.1]",
    ]
    planner = ReplayPlanner(replies)
    obs = make_obs(horizon=2)
    p0 = planner.plan(obs)
    assert p0 is not None and np.array_equal(p0, recorded[0]) and planner.last_error is None
    assert planner.plan(obs) is None
    assert planner.last_reply == "Sorry, I cannot help."
    assert planner.last_error is not None and "must start with" in planner.last_error
    p2 = planner.plan(obs)
    assert p2 is not None and np.array_equal(p2, recorded[1]) and planner.last_error is None
    assert planner.plan(obs) is None  # wrong length for horizon 2
    assert planner.last_error is not None and "expected horizon 2" in planner.last_error
    assert planner.remaining == 0
    assert planner.plan(obs) is None
    assert planner.last_error is not None and "no recorded replies left" in planner.last_error
    assert planner.last_reply is None


@pytest.mark.parametrize("replies", ["LVel:[0.1] AVel:[0.1]", [1, 2], None])
def test_replay_validation(replies: Any) -> None:
    with pytest.raises(TypeError, match="replies"):
        ReplayPlanner(replies)
