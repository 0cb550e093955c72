"""What the compiled (numba) paths share: the warning they fall back with, and the switch.

Two layers have compiled kernels, each with its NumPy reference: the reach tube of
`zonoreach.datadriven.LiftedReach` (`zonoreach.datadriven._kernels`) and the filter's
inner loops (`zonoreach.adjust._kernels`). When numba is missing, a kernel fails to
compile, or the environment variable ``ZONOREACH_NO_NUMBA`` is set, each warns once with
`CompiledPathWarning` and runs its NumPy reference.
"""

from __future__ import annotations

import os

__all__ = ["ENV_SWITCH", "CompiledPathWarning", "disabled_reason"]

ENV_SWITCH = "ZONOREACH_NO_NUMBA"
"""Environment variable that, when set (non-empty), turns every compiled path off."""


class CompiledPathWarning(RuntimeWarning):
    """A compiled (numba) path is unavailable: its NumPy reference runs instead (slower)."""


def disabled_reason() -> str | None:
    """Return why the compiled paths are switched off by the environment, or None."""
    return f"{ENV_SWITCH} is set" if os.environ.get(ENV_SWITCH) else None
