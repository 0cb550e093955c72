"""The filter's adjustment: from a colliding plan to the closest plan it can verify.

`Search` is the strategy for every model: one QP linearised at the planner's plan, then
projected-gradient attempts with restarts, then pull-backs towards the planner's plan
(SPEC.md §4). Tubes whose generators depend on the plan are re-computed and the problem
re-linearised around each candidate: once per plan and step (`Step.judged`), and, under
strict coverage, attempts whose plans leave the data end early (`OUTSIDE_IN_A_ROW`).
`BoxSearch` (a `trust_region` and a model with ``reach_box``) adjusts instead inside plan
boxes whose tube holds for every plan in them. The filter picks one of the two at
construction (`make_search`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from zonoreach._validation import FloatArray, readonly
from zonoreach.adjust import _kernels
from zonoreach.adjust._checker import Checked, Checker, ObstacleTable
from zonoreach.adjust.adjustment import (
    AdjustResult,
    PlanProblem,
    _clears,
    _distance,
    _linearized,
    _lowest,
    _same,
    adjust_plan,
    closest_safe_plan,
)
from zonoreach.adjust.config import FilterConfig
from zonoreach.datadriven.reach import PlanBoxTube, ReachModel, ReachTube, model_capabilities
from zonoreach.sets import Zonotope

#: An attempt ends after this many judged plans in a row (two rounds' worth) whose tubes
#: leave the data (strict coverage): the gradient sees only ``v*``, and rounds that stay
#: outside the data rarely lead back in (`Search.adjust`).
OUTSIDE_IN_A_ROW = 4


class ModelRefused(Exception):
    """The reach model raised ValueError for a plan (e.g. `LocalReach` without data)."""


@dataclass(frozen=True)
class Step:
    """What every adjustment attempt of one filter step shares.

    ``judged`` holds the plans whose own tubes the step has judged (keyed by the plan's
    bytes): a plan met again (e.g. a pull-back that the refinement repeats) is not
    reached and checked a second time.
    """

    R0: Zonotope
    lo: FloatArray  # input boxes of the whole plan (N + n_brake, m)
    hi: FloatArray
    sel: NDArray[np.intp]  # the checked tube sets
    table: ObstacleTable
    t0: float  # start of the adjustment (its time budget), on `_kernels.budget_clock`
    judged: dict[bytes, Attempt] = field(default_factory=dict, compare=False, repr=False)


@dataclass
class Attempt:
    """One adjustment attempt: its plan, the tube and problem it was judged with."""

    plan: FloatArray
    tube: ReachTube
    checked: Checked
    safe: bool
    min_v: float
    iterations: int
    box: PlanBoxTube | None = None
    pulled: bool = False  # already pulled back towards the planner's plan


class _Ranking:
    """`Search.ranking`'s key ``(stops, distance)`` of an attempt, each part computed once
    per attempt (memos by identity, which keep the attempts alive) and only when asked for."""

    def __init__(
        self, stops: Callable[[Attempt], bool], distance: Callable[[Attempt], float]
    ) -> None:
        self._parts = (stops, distance)
        self._memo: tuple[dict[int, tuple[Attempt, Any]], ...] = ({}, {})

    def _part(self, which: int, att: Attempt) -> Any:
        memo = self._memo[which]
        hit = memo.get(id(att))
        if hit is not None and hit[0] is att:
            return hit[1]
        out = self._parts[which](att)
        memo[id(att)] = (att, out)
        return out

    def stops(self, att: Attempt) -> bool:
        """Return whether ``att``'s plan stops though the planner's moves."""
        return bool(self._part(0, att))

    def __call__(self, att: Attempt) -> tuple[bool, float]:
        return self.stops(att), float(self._part(1, att))


def _closest(safe: list[Attempt], rank: _Ranking) -> Attempt:
    """Return ``min(safe, key=rank)`` (the only one without computing its key)."""
    return safe[0] if len(safe) == 1 else min(safe, key=rank)


class Search:
    """Find the closest plan to the planner's that the exact check passes (or the best try).

    Parameters
    ----------
    model : ReachModel
    config : FilterConfig
    checker : Checker
    """

    def __init__(self, model: ReachModel, config: FilterConfig, checker: Checker) -> None:
        self.model = model
        self.cfg = config.adjust
        self.inputs = config.inputs
        self.checker = checker
        # Under strict coverage the filter applies no plan whose tube leaves the data, so
        # the search does not stop at one either (`judge`).
        self.strict = config.check.strict_coverage
        self.scale = readonly(config.inputs.scale)
        self._unit = readonly(np.where(self.scale > 0, self.scale, 1.0))  # plan_distance's

    # ------------------------------------------------------------------ tubes
    def reach(self, R0: Zonotope, plan: FloatArray) -> ReachTube:
        """Return ``model.reach(R0, plan)``; a ValueError of the model is `ModelRefused`.

        A model may refuse a plan (`LocalReach` with too little data near it): that is an
        unverified plan, not an error of the caller.
        """
        try:
            return self.model.reach(R0, plan)
        except ValueError as exc:
            raise ModelRefused(str(exc)) from exc

    def judge(self, ctx: Step, att: Attempt, plan: FloatArray, iterations: int) -> Attempt:
        """Return ``plan`` judged exactly: with ``att``'s problem if its generators are the
        plan's own (plan-invariant), else with the plan's own tube and a problem built from it.

        Under strict coverage a plan whose own tube leaves the data is not safe, whatever
        its ``v*``: the filter would reject it, so the search goes on (to a slower or
        nearer plan whose tube stays covered). Plan-invariant tubes are the starting
        plan's, whose coverage says nothing of ``plan``; the filter's re-check decides.
        """
        tube, checked = att.tube, att.checked
        own = not tube.plan_invariant_generators
        if own:
            key = plan.tobytes()
            seen = ctx.judged.get(key)
            if seen is not None:
                return replace(seen, iterations=iterations, pulled=False)
            tube = self.reach(ctx.R0, plan)
            checked = self.checker.problem(tube, plan, ctx.lo, ctx.hi, ctx.sel, ctx.table)
        min_v = checked.problem._lowest_at(plan)
        safe = _clears(min_v) and (not own or self.usable(tube))
        res = Attempt(plan, tube, checked, safe, min_v, iterations)
        if own:
            ctx.judged[key] = res
        return res

    def usable(self, tube: ReachTube) -> bool:
        """Return whether the filter may apply a plan of ``tube`` (covered, or coverage not
        strict)."""
        return not self.strict or tube.coverage.covered

    def spent(self, ctx: Step) -> bool:
        """Return whether the step's adjustment time budget is spent."""
        return _kernels.budget_clock() - ctx.t0 >= self.cfg.time_budget

    def boxes(self, tube: ReachTube) -> bool:
        """Return whether ``tube``'s adjustment works in plan boxes (`BoxSearch` only)."""
        return False

    # ------------------------------------------------------------------ the search
    def run(self, ctx: Step, start: Attempt, target: FloatArray) -> tuple[Attempt, int]:
        """Return the closest safe plan to ``target`` found (else the best try), and the
        iterations spent.

        1. One QP linearised at ``target`` (`linearized_plan`, one iteration): when the
           linearisation is consistent (a plan that grazes an obstacle) its plan is the
           closest one to first order. 2. If it does not verify: the projected-gradient
           attempts with restarts, as many as the budgets allow. 3. Pull-backs towards
           ``target`` (`closest_safe_plan`) from the safe plan found and from the braking
           plan (the "slow down" side, which the gradient may not explore). Of the plans
           that verify, the moving ones first, the closest is kept (`ranking`). Every
           "safe" here is the exact evaluation of the plan's own tube (or of its box tube).
        """
        safe: list[Attempt] = []
        iterations = 0
        first, leaves = start, False
        if not start.tube.plan_invariant_generators:
            ctx.judged.setdefault(start.plan.tobytes(), start)  # judged by the filter
        if not self.boxes(start.tube) and self.cfg.max_iter > 0:
            problem = start.checked.problem
            # (`linearized_plan`, evaluated at its plan in the same compiled call)
            q = _linearized(problem, target, 1.0 + self.cfg.margin, self.scale, values=True)
            iterations = 1
            if _clears(problem._lowest_at(q)):  # the linearisation says safe: judge it
                att = self.judge(ctx, start, q, iterations)
                if att.safe:
                    safe.append(att)
                elif not start.tube.plan_invariant_generators:
                    # Near-safe: the gradient starts there, with its own tube. Unless its
                    # own tube both rejects it (the linearisation misjudged v*) and leaves
                    # the data (strict coverage): the linearisation at the planner's plan
                    # is wrong there on both counts, and the restarts come first.
                    first = att
                    leaves = not _clears(att.min_v) and not self.usable(att.tube)
        qp_step = bool(safe)
        if safe:
            chosen = safe[0]
        else:
            chosen, iterations = self._gradient(ctx, start, target, iterations, first, leaves)
            if chosen.safe:
                safe.append(chosen)
        if not safe:
            return chosen, iterations
        chosen, iterations = self._refine(ctx, start, target, safe, qp_step, iterations)
        chosen.iterations = iterations
        return chosen, iterations

    def _gradient(
        self,
        ctx: Step,
        start: Attempt,
        target: FloatArray,
        iterations: int,
        first: Attempt,
        leaves: bool = False,
    ) -> tuple[Attempt, int]:
        """Return the first safe gradient attempt (else the first) over the restarts.

        The first attempt (``near``, see `adjust`) starts at ``target`` with ``start``'s
        tube, or, when ``first`` is not ``start``, at ``first``: the QP's plan judged by
        its own tube, which did not verify it. ``leaves``: that tube rejects it and leaves
        the data, and the first attempt is skipped (its iterations go to the restarts, if
        any).
        """
        blends = (0.0, *self.cfg.restarts)
        chosen: Attempt | None = None
        for i, a in enumerate(blends):
            if i == 0 and leaves and len(blends) > 1:
                chosen = first
                continue
            # Every start gets a share of the iterations; unused ones carry over.
            cap = iterations + (self.cfg.max_iter - iterations) // (len(blends) - i)
            if i == 0 and first is not start:
                att = self.adjust(ctx, first, first.plan, iterations, cap, target, near=True)
            else:
                p0 = target if i == 0 else self._blend(ctx, target, a)
                att = self.adjust(ctx, start, p0, iterations, cap, target, near=i == 0)
            iterations = att.iterations
            if chosen is None or att.safe:
                chosen = att
            if att.safe or iterations >= self.cfg.max_iter or self.spent(ctx):
                break
        assert chosen is not None
        return chosen, iterations

    def _blend(self, ctx: Step, target: FloatArray, a: float) -> FloatArray:
        """Return the restart ``(1 - a) target + a brake``, clipped into the boxes."""
        brake = np.tile(self.inputs.brake, (target.shape[0], 1))
        return np.asarray(np.clip((1 - a) * target + a * brake, ctx.lo, ctx.hi))

    def _refine(
        self,
        ctx: Step,
        start: Attempt,
        target: FloatArray,
        safe: list[Attempt],
        qp_step: bool,
        iterations: int,
    ) -> tuple[Attempt, int]:
        """Return the closest of ``safe`` and of the pull-backs from it, and the iterations.

        Pull-backs after a successful QP step are made only where they are cheap
        (plan-invariant generators: no new tube) or the QP's plan stops the robot.
        """
        invariant = start.tube.plan_invariant_generators
        rank = self.ranking(start, target)
        chosen = safe[0]
        level = 1.0 + 0.5 * self.cfg.margin
        if (not qp_step or invariant or rank.stops(chosen)) and not chosen.pulled:
            iterations += self._pull_into(ctx, chosen, target, level, safe)
        chosen = _closest(safe, rank)
        # The braking plan's side ("slow down"), which the gradient may not explore: where
        # it costs no tube (plan-invariant generators), or the robot would stop anyway.
        if (invariant or rank.stops(chosen)) and not self.boxes(start.tube) and not self.spent(ctx):
            seed = self.braking(ctx, start)
            if seed.safe:
                safe.append(seed)
                iterations += self._pull_into(ctx, seed, target, level, safe)
                chosen = _closest(safe, rank)
        if rank.stops(chosen):
            # Every plan found stops the robot though the planner's moves: spend most of
            # the margin to find one that keeps moving (acceptance needs only v* > 1).
            iterations += self._pull_into(ctx, chosen, target, 1.0 + 0.1 * self.cfg.margin, safe)
            chosen = _closest(safe, rank)
        return chosen, iterations

    def _pull_into(
        self, ctx: Step, att: Attempt, target: FloatArray, level: float, safe: list[Attempt]
    ) -> int:
        """Append the pull-back from ``att`` to ``safe`` if it verifies; return its iterations."""
        if self.spent(ctx):
            return 0
        pulled = self.pull_back(ctx, att, target, level)
        if pulled is not None and pulled.safe:
            safe.append(pulled)
        return 1

    def braking(self, ctx: Step, start: Attempt) -> Attempt:
        """Return the all-braking plan (inside the boxes), judged exactly."""
        brake = np.clip(np.tile(self.inputs.brake, (ctx.lo.shape[0], 1)), ctx.lo, ctx.hi)
        return self.judge(ctx, start, brake, 0)

    def ranking(self, start: Attempt, target: FloatArray) -> _Ranking:
        """Return the sort key of safe attempts: (stops though the planner moves, distance).

        A plan *stops* when its first step moves the position centre by less than 1 % of
        what the planner's first step moves it (and the planner's moves it by more than
        0.1 mm): a verified plan that keeps moving is always preferred to one that stops
        (SPEC.md §4), whatever their distances to the planner's plan. The key's first
        part is also ``key.stops(att)`` (no distance computed), and both parts are
        computed once per attempt, only when asked for.
        """
        i, j = self.checker.dims

        def move(problem: PlanProblem, plan: FloatArray) -> float:
            """Distance (m) the position centre moves in the first step of ``plan``."""
            n = problem.C0.shape[1]  # the rows of centres 0 and 1 of `PlanProblem.centers`
            c = problem.C0[:2].reshape(-1) + problem._flat[0][: 2 * n] @ plan.reshape(-1)
            return math.hypot(float(c[n + i] - c[i]), float(c[n + j] - c[j]))

        refs: list[float] = []

        def stops(att: Attempt) -> bool:
            if not refs:
                refs.append(move(start.checked.problem, target))
            ref = refs[0]
            return ref > 1e-4 and move(att.checked.problem, att.plan) < 0.01 * ref

        def distance(att: Attempt) -> float:
            return _distance(att.plan, target, self._unit)

        return _Ranking(stops, distance)

    def pull_back(
        self, ctx: Step, att: Attempt, target: FloatArray, level: float
    ) -> Attempt | None:
        """Return `closest_safe_plan` from the safe attempt ``att`` towards ``target``, judged.

        For models whose generators depend on the plan, a pulled-back plan that fails its
        own exact check gets one more try half-way back to ``att.plan``.
        """
        problem = att.checked.problem
        q = closest_safe_plan(problem, target, att.plan, level=level, scale=self.scale)
        if _same(q, att.plan):
            return None
        if att.box is not None:  # exact in the box: its tube holds for every plan in it
            v, _ = problem.evaluate(q)
            min_v = _lowest(v)
            tube = att.box.tube_at(q)
            safe = _clears(min_v) and self.usable(tube)
            return Attempt(q, tube, att.checked, safe, min_v, att.iterations, att.box)
        res = self.judge(ctx, att, q, att.iterations)
        if res.safe or att.tube.plan_invariant_generators or self.spent(ctx):
            return res
        return self.judge(ctx, att, 0.5 * (q + att.plan), att.iterations)

    # ------------------------------------------------------------------ gradient
    def polyak(
        self, ctx: Step, att: Attempt, p0: FloatArray, iterations: int, cap: int
    ) -> tuple[AdjustResult, float]:
        """Return `adjust_plan` from ``p0`` within the step's budgets, and the time left."""
        budget = self.cfg.time_budget - (_kernels.budget_clock() - ctx.t0)
        res = adjust_plan(
            att.checked.problem,
            p0,
            margin=self.cfg.margin,
            max_iter=max(cap - iterations, 0),
            time_budget=max(budget, 0.0),
        )
        return res, budget

    def adjust(
        self,
        ctx: Step,
        start: Attempt,
        p0: FloatArray,
        iterations: int,
        cap: int,
        target: FloatArray,
        *,
        near: bool = False,
    ) -> Attempt:
        """Run the projected-gradient adjustment from ``p0`` until ``cap`` iterations.

        Affine models: one exact problem. Otherwise the tube is re-computed and the
        problem re-linearised around the current plan (first around ``p0``) until the
        linearisation says safe or the budgets are spent. A plan the linearisation calls
        safe is first pulled back towards ``target`` (`closest_safe_plan`, one more
        iteration) and judged by its own tube, so the pull-back costs no extra tube when
        it succeeds. When it fails:

        - no higher than the attempt's best ``v*``: the linearisation misjudged this
          round, and the attempt ends there with the pulled-back plan (one tube, not two);
        - higher, and its tube covered (or coverage not strict): the next round starts
          from the pulled-back plan, re-linearised at its own tube. It is the nearer of
          the two plans of the round, and the one whose tube is already known; the
          gradient's plan is not judged;
        - else the gradient's plan is judged by its own tube and the next round starts
          there, while the rounds raise the exact ``v*``.

        Under strict coverage the gradient sees only ``v*``, not coverage: rounds outside
        the data rarely lead back in. An attempt ends after `OUTSIDE_IN_A_ROW` judged
        plans in a row whose tubes leave the data; a ``near`` one (the first attempt,
        which explores the planner's neighbourhood) at its first such plan, and the
        restarts towards braking (slower plans, smaller tubes) get the iterations and the
        time. Tubes that `boxes` claims are adjusted in plan boxes instead
        (`adjust_in_boxes`).
        """
        if self.boxes(start.tube):
            return self.adjust_in_boxes(ctx, p0, iterations, cap)
        invariant = start.tube.plan_invariant_generators
        att = start
        if not invariant and not _same(p0, start.tube.plan):
            att = self.judge(ctx, start, p0, iterations)
        candidate = p0
        best = att.min_v  # the exact v* of the attempt's best plan so far
        # Judged plans in a row outside the data (`_outside`): the attempt's first plan
        # (``first`` until the next is judged) counts only if the next one leaves the data
        # too; a covered next plan resets the count, and the first's coverage is not read.
        first: Attempt | None = att
        outside = 0
        for _ in range(1 if invariant else self.cfg.max_relinearizations):
            exact = att  # (not invariant) ``candidate`` judged by its own tube
            res, budget = self.polyak(ctx, att, candidate, iterations, cap)
            iterations += res.iterations
            # A gradient that did not move (e.g. from a plan already safe) leaves a plan
            # whose exact judgement is known: it is not judged again.
            known = not invariant and _same(res.plan, exact.plan)
            candidate = res.plan
            att = Attempt(candidate, att.tube, att.checked, res.success, res.min_v, iterations)
            if res.success and not self.spent(ctx):
                pulled, iterations = self._pull_gradient(ctx, att, target, iterations)
                if pulled is not None:
                    outside, first = self._outside(pulled, outside, first), None
                    more = iterations < cap and budget > 0
                    leave = near or outside >= OUTSIDE_IN_A_ROW
                    after = self._after_pull(pulled, best, known, leave, more)
                    if after == "end":
                        return pulled
                    if after == "from":
                        # Higher than the best: the next round starts from it, at its own
                        # tube (known), instead of judging the gradient's plan.
                        att, candidate, best = pulled, pulled.plan, pulled.min_v
                        continue
            if invariant:
                break
            # Judge the candidate by its own tube (the linearisation is only local).
            if known:
                att = replace(exact, iterations=iterations, pulled=False)
            else:
                att = self.judge(ctx, att, candidate, iterations)
            outside, first = self._outside(att, outside, first), None
            # (``near``: the planner's neighbourhood leaves the data at its first such plan)
            ends = outside >= OUTSIDE_IN_A_ROW or (near and outside > 0)
            if att.safe or iterations >= cap or budget <= 0 or ends:
                break
            if not att.min_v > best:
                # The round did not raise the exact v*: the linearisations lead nowhere
                # from here, and the iterations left go to the next start.
                break
            best = att.min_v
        return att

    def _outside(self, att: Attempt, n: int, first: Attempt | None = None) -> int:
        """Return ``n + 1`` if ``att``'s own tube leaves the data (strict coverage), else 0:
        the count of judged plans in a row outside the data (`OUTSIDE_IN_A_ROW`). With
        ``first`` (the plan judged before ``att``, not counted yet), ``n`` is its count:
        `_outside` of ``first`` and 0, computed only if ``att`` leaves the data."""
        own = not att.tube.plan_invariant_generators
        if own and not self.usable(att.tube):
            return (n if first is None else self._outside(first, 0)) + 1
        return 0

    def _after_pull(
        self, pulled: Attempt, best: float, known: bool, leave: bool, more: bool
    ) -> str:
        """Return what a round does after its pulled-back plan was judged (`adjust`).

        "end" the attempt with ``pulled`` (safe; outside the data where ``leave`` says
        that ends the attempt; or, the round's plan not ``known`` exactly, no higher than
        the ``best`` ``v*``: the linearisation misjudged the round), "from" (start the
        next round there: higher than the best, its tube covered and ``more`` budget
        left) or "judge" (the round's gradient plan next). Plan-invariant tubes only end
        on a safe plan.
        """
        if pulled.safe:
            return "end"
        if pulled.tube.plan_invariant_generators:
            return "judge"
        usable = self.usable(pulled.tube)
        if (leave and not usable) or (not known and not pulled.min_v > best):
            return "end"
        if pulled.min_v > best and usable and more:
            return "from"
        return "judge"

    def adjust_in_boxes(self, ctx: Step, p0: FloatArray, iterations: int, cap: int) -> Attempt:
        """`BoxSearch` only (`boxes` is never True here)."""
        raise NotImplementedError

    def _pull_gradient(
        self, ctx: Step, att: Attempt, target: FloatArray, iterations: int
    ) -> tuple[Attempt | None, int]:
        """Return the pull-back of the gradient's plan ``att`` judged by its own tube (its
        ``safe`` says whether it verifies; None when the pull-back does not move)."""
        invariant = att.tube.plan_invariant_generators
        # One round where a new tube judges it anyway; two where it is exact.
        q = closest_safe_plan(
            att.checked.problem,
            target,
            att.plan,
            level=1.0 + 0.5 * self.cfg.margin,
            scale=self.scale,
            rounds=2 if invariant else 1,
        )
        iterations += 1
        if _same(q, att.plan):
            return None, iterations
        res = self.judge(ctx, att, q, iterations)
        res.pulled = res.safe
        return res, iterations


class BoxSearch(Search):
    """`Search` with plan boxes: exact in each trust region, a new box when it fails."""

    def boxes(self, tube: ReachTube) -> bool:
        return not tube.plan_invariant_generators

    def _reach_box(self, R0: Zonotope, lo: FloatArray, hi: FloatArray) -> PlanBoxTube:
        """Return ``model.reach_box(R0, lo, hi)``, refusals as in `reach`."""
        try:
            return self.model.reach_box(R0, lo, hi)  # type: ignore[attr-defined, no-any-return]
        except ValueError as exc:
            raise ModelRefused(str(exc)) from exc

    def adjust_in_boxes(self, ctx: Step, p0: FloatArray, iterations: int, cap: int) -> Attempt:
        """Run the projected-gradient adjustment from ``p0`` in plan boxes around it.

        Each box (``candidate +- trust_region``, in the input boxes) has one tube for every
        plan in it, so the gradient's plan is judged exactly there; a plan that fails gets
        a new box around it, up to ``max_relinearizations`` boxes.
        """
        tr = self.cfg.trust_region
        assert tr is not None
        candidate = p0
        att: Attempt | None = None
        for _ in range(self.cfg.max_relinearizations):
            box_lo = np.clip(candidate - tr, ctx.lo, ctx.hi)
            box_hi = np.clip(candidate + tr, ctx.lo, ctx.hi)
            box = self._reach_box(ctx.R0, box_lo, box_hi)
            tube = box.tube_at(candidate)
            checked = self.checker.problem(tube, candidate, box_lo, box_hi, ctx.sel, ctx.table)
            here = Attempt(candidate, tube, checked, False, -np.inf, iterations, box)
            res, budget = self.polyak(ctx, here, candidate, iterations, cap)
            iterations += res.iterations
            candidate = res.plan
            # Exact: the box tube holds for the candidate, which stays in the box.
            tube = box.tube_at(candidate)
            ok = res.success and self.usable(tube)
            att = Attempt(candidate, tube, checked, ok, res.min_v, iterations, box)
            if ok or iterations >= cap or budget <= 0:
                break
        assert att is not None
        return att


def make_search(model: ReachModel, config: FilterConfig, checker: Checker) -> Search:
    """Return the adjustment strategy of a filter: chosen once, at construction."""
    if config.adjust.trust_region is not None and "plan_box" in model_capabilities(model):
        return BoxSearch(model, config, checker)
    return Search(model, config, checker)
