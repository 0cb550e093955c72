"""Reach models outside the public API of `zonoreach.datadriven` (experimental).

`ScheduledReach` (affine fits per heading window), `LocalReach` (an affine fit per reach
step) and `LinearDataDrivenReach` (the matrix-zonotope model of a linear system,
Alanwar et al. 2021) share the base of the public models
(`zonoreach.datadriven.base.ReachModelBase`), but they are not meant to drive the
safety filter:

* behind the fail-closed filter their tubes are almost never covered (the affine and
  scheduled fits leave residual boxes and Lipschitz terms that the data cover on 0 to 1
  of 20 random tubes per robot of the tests' black-box family), so the filter falls back
  to its backup plan;
* `ScheduledReach`'s windows of about 50 samples under-estimate its error terms;
* `LinearDataDrivenReach` is sound only for linear systems, which its coverage cannot
  check.

Use `zonoreach.datadriven.LiftedReach` (or `zonoreach.datadriven.LipschitzReach`). This
package sits beside `zonoreach.adjust`: it may import `zonoreach.datadriven` and
`zonoreach.sets`, and nothing in those imports it.
"""

from zonoreach.experimental.linear import LinearDataDrivenReach
from zonoreach.experimental.local import LocalReach, ScheduledReach

__all__ = ["LinearDataDrivenReach", "LocalReach", "ScheduledReach"]
