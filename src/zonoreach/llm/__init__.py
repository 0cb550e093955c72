"""LLM adapter: prompt, strict reply parser, and planners (SPEC.md §5).

`build_prompt` turns an `Observation` into the paper's prompt; `parse_plan` /
`format_plan` read and write the reply format ``LVel:[v1,...,vN] AVel:[w1,...,wN]``; the
planners (`OpenAIPlanner`, `HeuristicPlanner`, `ReplayPlanner`, `AdversarialPlanner`)
share the `Planner` protocol ``plan(observation) -> ndarray (N, 2) | None``.

This layer imports only numpy, the standard library and `zonoreach.observation`; the
``openai`` package (extra ``llm``) is imported when an `OpenAIPlanner` is created.
"""

from .parser import PLAN_LABELS, PlanParseError, format_plan, parse_plan
from .planners import (
    DEFAULT_BASE_URL,
    DEFAULT_MODEL,
    AdversarialPlanner,
    HeuristicPlanner,
    OpenAIPlanner,
    Planner,
    ReplayPlanner,
)
from .prompt import DEFAULT_PROMPT_V_MIN, DEFAULT_ROBOT, build_prompt

__all__ = [
    "PLAN_LABELS",
    "PlanParseError",
    "format_plan",
    "parse_plan",
    "build_prompt",
    "DEFAULT_PROMPT_V_MIN",
    "DEFAULT_ROBOT",
    "Planner",
    "OpenAIPlanner",
    "HeuristicPlanner",
    "ReplayPlanner",
    "AdversarialPlanner",
    "DEFAULT_MODEL",
    "DEFAULT_BASE_URL",
]
