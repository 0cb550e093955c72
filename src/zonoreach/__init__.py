"""zonoreach: provably safe LLM-driven robots via data-driven zonotope reachability.

Every public name has one import path, its layer's subpackage (imports only go
downwards):

- `zonoreach.sets`: intervals, zonotopes, constrained zonotopes, the emptiness LP;
- `zonoreach.datadriven`: data, reach models fitted to it (`LiftedReach` is the default),
  reach tubes and their coverage, the Monte-Carlo audit;
- `zonoreach.experimental`: reach models that are sound only in part of their use;
- `zonoreach.adjust`: the collision check, plan adjustment and `SafetyFilter`;
- `zonoreach.llm`: prompts, the strict parser and planners (an OpenAI-compatible client,
  offline stand-ins);
- `zonoreach.sim`: black-box robots, worlds, lidar, closed-loop episodes and campaigns.

Only `Observation`, what a planner sees (shared by `llm` and `sim`), lives here.

>>> from zonoreach.adjust import SafetyFilter
>>> from zonoreach.datadriven import LiftedReach
>>> from zonoreach.sets import Zonotope
"""

from zonoreach.observation import Observation

__version__ = "0.1.0"
"""The package version."""

__all__ = ["Observation", "__version__"]
