"""LLM adapter: prompt, strict reply parser, and planners (SPEC.md §5).

`build_prompt` turns an `Observation` into the paper's prompt; `parse_plan` /
`format_plan` read and write the reply format ``LVel:[v1,...,vN] AVel:[w1,...,wN]``; the
planners (`OpenAIPlanner`, `HeuristicPlanner`, `ReplayPlanner`, `AdversarialPlanner`)
share the `Planner` protocol ``plan(observation) -> ndarray (N, 2) | None``.

This layer imports only numpy, the standard library and `zonoreach.observation`;
`OpenAIPlanner` speaks HTTP with the standard library (no client package is needed).
"""

from .parser import (
    PLAN_LABELS,
    REPLY_FORMATS,
    PlanParseError,
    format_plan,
    format_plan_json,
    max_reply_chars,
    parse_plan,
    parse_plan_json,
)
from .planners import (
    DEFAULT_BASE_URL,
    DEFAULT_MODEL,
    RESPONSE_FORMAT_TYPES,
    AdversarialPlanner,
    HeuristicPlanner,
    OpenAIPlanner,
    Planner,
    PlannerStats,
    ReplayPlanner,
    default_max_response_bytes,
    default_max_tokens,
)
from .prompt import (
    DEFAULT_CAR_ROBOT,
    DEFAULT_PROMPT_V_MIN,
    DEFAULT_ROBOT,
    PROMPT_STYLES,
    build_prompt,
    input_specs,
    plan_json_schema,
)

__all__ = [
    "PLAN_LABELS",
    "REPLY_FORMATS",
    "PlanParseError",
    "format_plan",
    "format_plan_json",
    "max_reply_chars",
    "parse_plan",
    "parse_plan_json",
    "build_prompt",
    "plan_json_schema",
    "input_specs",
    "DEFAULT_PROMPT_V_MIN",
    "DEFAULT_ROBOT",
    "DEFAULT_CAR_ROBOT",
    "PROMPT_STYLES",
    "Planner",
    "OpenAIPlanner",
    "HeuristicPlanner",
    "ReplayPlanner",
    "AdversarialPlanner",
    "PlannerStats",
    "DEFAULT_MODEL",
    "DEFAULT_BASE_URL",
    "RESPONSE_FORMAT_TYPES",
    "default_max_tokens",
    "default_max_response_bytes",
]
