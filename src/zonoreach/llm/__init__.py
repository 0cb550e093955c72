"""LLM adapter: prompt, strict reply parser, and planners (SPEC.md §5).

`build_prompt` turns an `Observation` into the paper's prompt (`plan_json_schema` is the
JSON schema of the structured reply); `parse_plan` reads the reply format
``LVel:[v1,...,vN] AVel:[w1,...,wN]``; the planners (`OpenAIPlanner`,
`HeuristicPlanner`, `ReplayPlanner`, `AdversarialPlanner`) share the `Planner` protocol
``plan(observation) -> ndarray (N, 2) | None``.

Constants and helpers are imported from their modules: `zonoreach.llm.parser`
(``format_plan``, ``format_plan_json``, ``parse_plan_json``, ``max_reply_chars``,
``PLAN_LABELS``, ``REPLY_FORMATS``), `zonoreach.llm.prompt` (``input_specs``,
``PROMPT_STYLES``, ``DEFAULT_ROBOT``, ``DEFAULT_CAR_ROBOT``, ``DEFAULT_PROMPT_V_MIN``) and
`zonoreach.llm.planners` (``DEFAULT_MODEL``, ``DEFAULT_BASE_URL``,
``RESPONSE_FORMAT_TYPES``, ``default_max_tokens``, ``default_max_response_bytes``).

This layer imports only numpy, the standard library and `zonoreach.observation`;
`OpenAIPlanner` speaks HTTP with the standard library (no client package is needed).
"""

from .parser import PlanParseError, parse_plan
from .planners import (
    AdversarialPlanner,
    HeuristicPlanner,
    OpenAIPlanner,
    Planner,
    PlannerStats,
    ReplayPlanner,
)
from .prompt import build_prompt, plan_json_schema

__all__ = [
    "AdversarialPlanner",
    "HeuristicPlanner",
    "OpenAIPlanner",
    "PlanParseError",
    "Planner",
    "PlannerStats",
    "ReplayPlanner",
    "build_prompt",
    "parse_plan",
    "plan_json_schema",
]
