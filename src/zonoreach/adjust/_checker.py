"""The filter's exact checks: obstacle tables, adjustment problems and collision reports.

Everything here runs on trusted arrays (the filter validated its inputs, the model built
the tubes) and in batch over all (tube set, obstacle) pairs:

- `ObstacleTable`: the obstacles' outward-rounded box hulls and the obstacle half of the
  gauge tables, built once per obstacle list (a map's obstacles: once per episode);
- `Checker.problem`: the `PlanProblem` of a tube, with the obstacles that no admissible
  plan brings near (box hulls apart for every centre in the boxes) dropped in batch;
- `Checker.report` / `Checker.check`: the exact `CollisionReport` over all obstacles, the
  dropped ones proven apart again by box hulls on the report's own sets.
"""

from __future__ import annotations

import operator
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from zonoreach._validation import FloatArray, frozen, readonly
from zonoreach.adjust import _kernels
from zonoreach.adjust.adjustment import PlanProblem, _same, flat_jacobians
from zonoreach.adjust.collision import (
    CERT_TOL,
    CollisionReport,
    GaugeTable,
    ObstacleSide,
    PairEvaluator,
    TubeSets,
    TubeSide,
    _Completion,
    _evaluate_report,
    _outward,
    check_tube,
)
from zonoreach.datadriven.lifted import packed_generators
from zonoreach.datadriven.reach import ReachTube
from zonoreach.sets import ConZonotope, Zonotope

#: `CollisionReport.method` of a pair without (0) and with (1) a gauge evaluation.
_METHODS = np.array(["box", "gauge"])
#: The obstacle side of no obstacle (an evaluator with none near).
_NO_OBSTACLES = ObstacleSide(np.zeros((0, 2)), [])
#: `_kernels.problem_complete`'s obstacle arguments without obstacles (``skip``, the
#: obstacle side, ``inv_den``, ``den0``, all empty): the tube side only.
_NO_GAUGE = (
    np.zeros((0, 0), dtype=np.bool_),
    np.zeros((0, 0, 2)),
    np.zeros((0, 2, 0)),
    np.zeros((0, 0)),
    np.zeros((0, 2)),
    np.zeros((0, 0)),
    np.zeros((0, 0), dtype=np.bool_),
)
#: `_kernels.gauge_report`'s gauge arrays for no evaluated pair (normals, denominators,
#: obstacle centres, the tube's generators (a placeholder), obstacle generators and radii).
_NO_PAIRS = (
    (np.zeros((0, 0, 2)), np.zeros((0, 0, 2))),
    (np.zeros((0, 2)), np.zeros((0, 2), dtype=np.bool_), False),
    (np.zeros((0, 2)), None, np.zeros((0, 2, 0)), np.zeros((0, 2))),
)


class ObstacleTable:
    """The obstacles of one filter step, prepared for every check of the step.

    Attributes
    ----------
    obstacles : tuple of Zonotope or ConZonotope
    lo, hi : ndarray, shape (O, 2)
        Outward-rounded box hulls (a comparison of two such boxes is a proof).
    plain : bool
        All obstacles are plain zonotopes (the gauge route); otherwise the checks take
        the general `PairEvaluator` route, LPs included.
    """

    def __init__(self, obstacles: tuple[Any, ...]) -> None:
        self.obstacles = obstacles
        O = len(obstacles)
        c = np.array([ob.center for ob in obstacles]).reshape(O, 2)
        gens = [ob.generators for ob in obstacles]
        r = np.array([np.abs(G).sum(axis=1) for G in gens]).reshape(O, 2)
        width = max((G.shape[1] for G in gens), default=0)
        self.lo, self.hi = _outward(c - r, c + r, width)
        self.plain = all(
            isinstance(ob, Zonotope) or (isinstance(ob, ConZonotope) and ob.n_constraints == 0)
            for ob in obstacles
        )
        self._centers, self._gens = c, gens
        self._subsets: dict[bytes | None, tuple[tuple[Any, ...], ObstacleSide | None, Any]] = {}
        self._methods: dict[tuple[int, bytes], tuple[NDArray[np.bool_], NDArray[np.str_]]] = {}

    def same(self, obstacles: Sequence[Any]) -> bool:
        """Return whether ``obstacles`` are these very objects (a map's, step after step)."""
        mine = self.obstacles
        return mine is obstacles or (
            len(mine) == len(obstacles) and all(map(operator.is_, mine, obstacles))
        )

    def methods(self, K: int, keep: NDArray[np.intp]) -> tuple[NDArray[np.bool_], NDArray[np.str_]]:
        """Return which pairs (K, O) of a compiled report have a gauge evaluation (the
        obstacles ``keep``, for every set) and its ``method`` array ("gauge" there, "box"
        elsewhere); read-only, one pair of arrays per ``K`` and ``keep``."""
        key = (K, keep.tobytes())
        hit = self._methods.get(key)
        if hit is None:
            has = np.zeros((K, len(self.obstacles)), dtype=np.bool_)
            has[:, keep] = True
            hit = (frozen(has), frozen(_METHODS.take(has.view(np.uint8))))
            if len(self._methods) > 64:
                self._methods.clear()
            self._methods[key] = hit
        return hit

    def near(
        self, radii: FloatArray, c_lo: FloatArray, c_hi: FloatArray
    ) -> NDArray[np.intp] | None:
        """Return the obstacles whose box hull meets a set's for some centre in the box.

        ``radii`` (K, 2) are the sets' box radii, ``[c_lo, c_hi]`` (K, 2) bounds their
        centres. The others are proven apart from every set with a centre in the box (a
        box-hull test, never a distance heuristic), in one batch over all pairs. None: all
        are kept.
        """
        if not self.obstacles:
            return None
        apart = _apart(c_lo - radii, c_hi + radii, self.lo, self.hi)  # (K, O)
        near = ~apart.all(axis=0)
        if near.all():
            return None
        return np.flatnonzero(near)

    def subset(
        self, keep: NDArray[np.intp] | None
    ) -> tuple[tuple[Any, ...], ObstacleSide | None, tuple[FloatArray, FloatArray]]:
        """Return the obstacles ``keep`` (None: all), their gauge half and hulls.

        The gauge half (None unless all obstacles are plain zonotopes) is built for the
        obstacles kept only, once per ``keep``: far obstacles cost their box hull only.
        """
        key = None if keep is None else keep.tobytes()
        hit = self._subsets.get(key)
        if hit is None:
            idx = np.arange(len(self.obstacles)) if keep is None else keep
            obs = self.obstacles if keep is None else tuple(self.obstacles[i] for i in idx)
            side = None
            if self.plain and obs:
                side = ObstacleSide(self._centers[idx], [self._gens[i] for i in idx])
                side.NO = _kernels.plain(side.NO)  # (the compiled calls' array type)
            hit = (obs, side, (self.lo[idx], self.hi[idx]))
            if len(self._subsets) > 64:
                self._subsets.clear()
            self._subsets[key] = hit
        return hit


def _apart(
    lo_R: FloatArray, hi_R: FloatArray, lo_O: FloatArray, hi_O: FloatArray
) -> NDArray[np.bool_]:
    """Return which boxes (K, 2) and (O, 2) are apart, (K, O): a pre-filter (compiled when
    it can be; the reports' box proofs are NumPy's)."""
    if _kernels.available():
        c = np.ascontiguousarray
        return _kernels.boxes_apart(c(lo_R), c(hi_R), c(lo_O), c(hi_O))  # type: ignore[no-any-return]
    return np.asarray(((lo_R[:, None] > hi_O[None]) | (lo_O[None] > hi_R[:, None])).any(axis=2))


@dataclass(slots=True, eq=False)
class Checked:
    """A tube's adjustment problem, and the generators it was built from."""

    problem: PlanProblem
    _sources: tuple[FloatArray, ...] | None  # None: those of ``origin``'s sets
    table: ObstacleTable
    side: TubeSide | None = None  # their tube side, when no gauge table holds it
    #: The tube and checked steps it was built from, when its sets were not read (a
    #: compiled lifted tube's buffer: `packed_generators`).
    origin: tuple[ReachTube, NDArray[np.intp]] | None = None

    @property
    def sources(self) -> tuple[FloatArray, ...]:
        """The checked sets' generators (full state dimension)."""
        if self._sources is not None:
            return self._sources
        assert self.origin is not None
        tube, sel = self.origin
        sets = tube.sets
        return tuple([sets[k].generators for k in sel.tolist()])


class Checker:
    """The exact checks of one filter, with the caches that outlive a step.

    Parameters
    ----------
    dims : pair of int
        Position-plane coordinates.
    backend : str or None
        LP backend for constrained obstacles.
    """

    def __init__(self, dims: tuple[int, int], backend: str | None) -> None:
        self.dims = dims
        self._ij = np.array(dims, dtype=np.intp)  # `dims` as an index array
        self.backend = backend
        self._table: ObstacleTable | None = None
        self._sides: dict[Any, tuple[Any, TubeSide]] = {}
        self._gauges: dict[Any, tuple[Any, GaugeTable]] = {}
        self._r0: tuple[ObstacleTable, FloatArray, bytes, PairEvaluator] | None = None
        self._r0_plane: tuple[FloatArray, FloatArray, FloatArray] | None = None
        self._aranges: dict[int, NDArray[np.intp]] = {}

    # ------------------------------------------------------------------ obstacles
    def last_table(self, obstacles: Any) -> ObstacleTable | None:
        """Return the last table if ``obstacles`` (a list or tuple, unvalidated) holds its
        very objects, in order (a map's, step after step), else None.

        Those objects were validated when the table was made, and zonotopes are
        immutable, so they need no second validation.
        """
        last = self._table
        if last is not None and isinstance(obstacles, (list, tuple)) and last.same(obstacles):
            return last
        return None

    def obstacles(self, obstacles: tuple[Any, ...]) -> ObstacleTable:
        """Return the table of ``obstacles``; the last one is reused for the same objects."""
        last = self._table
        if last is not None and last.same(obstacles):
            return last
        self._table = ObstacleTable(obstacles)
        return self._table

    # ------------------------------------------------------------------ problems
    def tube_side(self, tube: ReachTube, sel: NDArray[np.intp]) -> tuple[tuple[Any, ...], TubeSide]:
        """Return the checked sets' generators and the tube half of their gauge tables.

        Tubes with plan-invariant generators share the very arrays across plans, so their
        side is cached by the arrays' identity (the entry keeps them alive, so an identity
        never repeats) and merged once; other tubes get a side built in one batch
        (`TubeSide._from_stack`).
        """
        src = tuple(tube.sets[int(k)].generators for k in sel)
        if not tube.plan_invariant_generators:
            return src, TubeSide._from_stack(self._stack(src))
        key = tuple(id(G) for G in src)
        hit = self._sides.get(key)
        if hit is not None and all(a is b for a, b in zip(hit[0], src, strict=True)):
            return src, hit[1]
        # Cached across steps: merging parallel generators (fewest candidate normals, so
        # the cheapest evaluations) pays off here.
        i, j = self.dims
        side = TubeSide([G[[i, j]] for G in src])
        if len(self._sides) > 64:
            self._sides.clear()
        self._sides[key] = (src, side)
        return src, side

    def _stack(self, src: tuple[FloatArray, ...], compiled: bool | None = None) -> FloatArray:
        """Return the position rows of ``src`` stacked and zero padded, (K, 2, P0).

        Compiled (`zonoreach.adjust._kernels.stack_planes`) when it can be; ``compiled``
        False forces the NumPy reference.
        """
        i, j = self.dims
        if (compiled is None or compiled) and src and _kernels.available():
            offsets = np.cumsum([0] + [G.shape[1] for G in src])
            return _kernels.stack_planes(np.concatenate(src, axis=1), offsets, i, j)  # type: ignore[no-any-return]
        G0 = np.zeros((len(src), 2, max((G.shape[1] for G in src), default=0)))
        for k, G in enumerate(src):
            p = G.shape[1]
            G0[k, 0, :p] = G[i]
            G0[k, 1, :p] = G[j]
        return G0

    def problem(
        self,
        tube: ReachTube,
        plan: FloatArray,
        lo: FloatArray,
        hi: FloatArray,
        sel: NDArray[np.intp],
        table: ObstacleTable,
        compiled: bool | None = None,
    ) -> Checked:
        """Return the adjustment problem of ``tube`` linearised at ``plan`` (its own plan).

        The box of every admissible centre (of the linearisation) drops, in batch, the
        obstacles apart from every set for all of them, and the evaluator skips the pairs
        apart for all of them. That is a proof for the tube at ``plan`` (its centres lie
        in the box), and for every plan in the boxes with plan-invariant generators; the
        re-check relies on it only there. Built by two compiled calls when it can be
        (`_problem_compiled`); ``compiled=False`` forces the NumPy reference.
        """
        fast = (
            None if compiled is False else self._problem_compiled(tube, plan, (lo, hi), sel, table)
        )
        if fast is not None:
            return fast
        J = tube.jacobians
        full, pos, abs_full = flat_jacobians(J, self.dims)
        C0, c_lo, c_hi = self._center_boxes(tube.centers, full, abs_full, plan, lo, hi, sel)
        src, side = self.tube_side(tube, sel)
        keep = table.near(side.radii, c_lo, c_hi)
        evaluator = self._evaluator(tube, src, side, table, keep, c_lo, c_hi)
        if sel.shape[0] != J.shape[0] - 1:  # a lookahead: only the checked rows
            rows = np.concatenate([[0], sel])
            C0, J = C0[rows], J[rows]
            full, pos, abs_full = flat_jacobians(J, self.dims)
        problem = PlanProblem._trusted(C0, J, lo, hi, evaluator, self.dims, keep, (full, pos))
        return Checked(problem, src, table)

    def _problem_compiled(
        self,
        tube: ReachTube,
        plan: FloatArray,
        box: tuple[FloatArray, FloatArray],
        sel: NDArray[np.intp],
        table: ObstacleTable,
    ) -> Checked | None:
        """Return `problem` (``box``: its ``lo``, ``hi``) from two compiled calls, or None
        where they do not apply.

        `zonoreach.adjust._kernels.problem_geometry` (flattened Jacobians, centre boxes,
        the stacked tube side, the obstacles near the boxes, in one buffer) and
        `_kernels.problem_gauge` (the gauge table of the obstacles kept and its
        pre-filter, `_kernels.gauge_build` of the buffer read in place): the arrays of the
        NumPy route, for tubes whose generators depend on the plan, every set but ``R_0``
        checked, and plain zonotope obstacles, some of them near. Python makes only the
        views it reads (the tube side's others on first use, `TubeSide._from_buffer`).
        """
        K = sel.shape[0]
        lo, hi = box
        if (
            tube.plan_invariant_generators
            or K != tube.centers.shape[0] - 1  # (N + 1 sets; their sets are not read)
            or not table.plain
            or not table.obstacles
            or not _kernels.available()
        ):
            return None
        packed = packed_generators(tube)  # a reach kernel's tube: its generator buffer
        src: tuple[FloatArray, ...] | None = None  # (its sets are not read)
        origin = (tube, sel) if packed is not None else None
        if packed is not None:
            G, counts, P0 = packed
        else:
            sets = tube.sets
            src = tuple([sets[k].generators for k in sel.tolist()])
            widths = [G.shape[1] for G in src]
            G, counts, P0 = np.concatenate(src, axis=1), np.array(widths, np.intp), max(widths)
        if not P0:
            return None
        i, j = self.dims
        c = np.ascontiguousarray
        centers, J = tube.centers, tube.jacobians
        if packed is None:  # (a reach kernel's arrays are C-contiguous float64)
            centers, J = c(centers, dtype=float), c(J, dtype=float)
        R, N, n, m = J.shape
        plan_c = c(plan, dtype=float)
        geometry = _kernels.problem_geometry_lazy(
            centers,
            J,
            G,
            counts,
            c(sel, dtype=np.intp),
            plan_c,
            c(lo, dtype=float),
            c(hi, dtype=float),
            i,
            j,
            table.lo,
            table.hi,
            packed is not None,
        )
        buf, near = geometry
        # The views the step reads in Python (the tube side's others on first use,
        # `TubeSide._from_buffer`; `_kernels.problem_gauge` reads them in place): the
        # offsets of `_kernels.geometry_ends`.
        Nm, Rn = N * m, R * n
        e0, e1, e2, e3, e4, _ = _kernels.geometry_ends(R, n, Nm, K, P0)
        flat = buf[:e0].reshape(Rn + 2 * (R - 1), Nm)
        full, pos, C0, c0 = flat[:Rn], flat[Rn:], buf[e0 : e0 + Rn].reshape(R, n), buf[e0 + Rn : e1]
        NR = buf[e3:e4].reshape(K, P0, 2)  # (complete for the sets of kept pairs)
        dims = (R, n, Nm, K, P0)
        keep = None if near.shape[0] == len(table.obstacles) else near
        obs, oside, hulls = table.subset(keep)
        if oside is None:  # no obstacle near: an empty evaluator, as the NumPy route's
            done = _Completion((buf, *dims, *_NO_GAUGE), False)
            side = TubeSide._from_buffer(buf, dims, None, done)
            side.radii = side.dER = buf[e2 - 2 * K : e2].reshape(K, 2)
            side.G0 = buf[e2 : e2 + 2 * K * P0].reshape(K, 2, P0)
            c_lo, c_hi = buf[e1 : e1 + 4 * K].reshape(2, K, 2)
            ev = PairEvaluator._trusted(side, obs, _NO_OBSTACLES, hulls, c_lo, c_hi)
            problem = PlanProblem._trusted(
                C0, tube.jacobians, lo, hi, ev, self.dims, keep, (full, pos)
            )
            return Checked(problem, src, table, side, origin)
        oc = oside.centers
        # The gauge of the pairs the box pre-filter keeps; the rest (the other sets'
        # normals, the other pairs' denominators) when a report or a NumPy route first
        # reads them (`_Completion`): a rejected plan's problem never needs them.
        ob = (oside.NO, oside.GO0, oside.dOO, oside.dEO)
        inv, den0, skip, pairs, any0, v, grad, low = _kernels.problem_gauge_lazy(
            buf, *dims, *ob, *hulls, plan_c, oc
        )
        done = _Completion((buf, *dims, skip, *ob, inv, den0), bool(any0))
        side = TubeSide._from_buffer(buf, dims, None, done)
        # The two views every report reads (`_gauge_report`), as `TubeSide.__getattr__`
        # would make them on first use: made here, they cost less than its look-up.
        side.radii = side.dER = buf[e2 - 2 * K : e2].reshape(K, 2)
        side.G0 = buf[e2 : e2 + 2 * K * P0].reshape(K, 2, P0)
        gauge = GaugeTable._from_arrays(side, oside, (inv, den0, any0), done)
        ev = PairEvaluator._trusted(side, obs, oside, hulls, None, None, gauge, skip)
        fast = (c0, pos, pairs, oc, NR, oside.NO, inv, den0, bool(any0))
        # With its compiled evaluation (`PlanProblem._set_fast`) and its values at its own
        # plan (`plan_values` in the same call; `PlanProblem.evaluate`'s memo): every
        # caller evaluates it there first.
        parts = (C0, tube.jacobians, lo, hi, ev, self.dims, keep, (full, pos))
        problem = PlanProblem._evaluated(parts, fast, plan, v, grad, low)
        return Checked(problem, src, table, None, origin)

    def _center_boxes(
        self,
        centers: FloatArray,
        full: FloatArray,
        abs_full: FloatArray,
        plan: FloatArray,
        lo: FloatArray,
        hi: FloatArray,
        sel: NDArray[np.intp],
        compiled: bool | None = None,
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Return the zero-plan centres ``C0`` (R, n) and the boxes ``c_lo``, ``c_hi`` (K, 2)
        of the checked sets' position centres over every plan in ``[lo, hi]``.

        Compiled (`zonoreach.adjust._kernels.center_boxes_into`) when it can be; ``compiled``
        False forces this NumPy reference.
        """
        if _kernels.wanted(compiled):
            c = np.ascontiguousarray
            C0 = np.empty(centers.shape)
            c_lo, c_hi = np.empty((sel.shape[0], 2)), np.empty((sel.shape[0], 2))
            _kernels.center_boxes_into(
                c(centers, dtype=float),
                c(full),
                c(abs_full),
                c(plan, dtype=float).reshape(-1),
                c(lo, dtype=float).reshape(-1),
                c(hi, dtype=float).reshape(-1),
                c(sel, dtype=np.intp),
                self.dims[0],
                self.dims[1],
                C0,
                c_lo,
                c_hi,
            )
            return C0, c_lo, c_hi
        dims = list(self.dims)
        shape = centers.shape
        C0 = centers - (full @ plan.ravel()).reshape(shape)
        mid, rad = (lo + hi) / 2.0, (hi - lo) / 2.0
        c_mid = C0 + (full @ mid.ravel()).reshape(shape)
        c_rad = (abs_full @ rad.ravel()).reshape(shape)
        c_lo, c_hi = (c_mid - c_rad)[sel][:, dims], (c_mid + c_rad)[sel][:, dims]
        return C0, c_lo, c_hi

    def _evaluator(
        self,
        tube: ReachTube,
        src: tuple[FloatArray, ...],
        side: TubeSide,
        table: ObstacleTable,
        keep: NDArray[np.intp] | None,
        c_lo: FloatArray,
        c_hi: FloatArray,
    ) -> PairEvaluator:
        obs, oside, hulls = table.subset(keep)
        if oside is None and obs:  # constrained obstacles: the general route (LPs)
            i, j = self.dims
            gens = [G[[i, j]] for G in src]
            return PairEvaluator(
                gens, obs, backend=self.backend, center_lo=c_lo, center_hi=c_hi, tube_side=side
            )
        if oside is None:
            oside = ObstacleSide(np.zeros((0, 2)), [])
        if not tube.plan_invariant_generators or not obs:
            return PairEvaluator._trusted(side, obs, oside, hulls, c_lo, c_hi)
        # Plan-invariant generators: the gauge table of this side and these obstacles is
        # the same at every step with the same map, so it is cached (by identity; the
        # entry keeps both alive, so an identity never repeats).
        key = (id(side), id(table), None if keep is None else keep.tobytes())
        hit = self._gauges.get(key)
        if hit is not None and hit[0][0] is side and hit[0][1] is table:
            return PairEvaluator._trusted(side, obs, oside, hulls, c_lo, c_hi, gauge=hit[1])
        ev = PairEvaluator._trusted(side, obs, oside, hulls, c_lo, c_hi)
        if ev.gauge is not None:
            if len(self._gauges) > 32:
                self._gauges.clear()
            self._gauges[key] = ((side, table), ev.gauge)
        return ev

    # ------------------------------------------------------------------ reports
    def report(
        self,
        checked: Checked,
        tube: ReachTube,
        sel: NDArray[np.intp],
        compiled: bool | None = None,
    ) -> CollisionReport:
        """Return the exact report of ``tube`` with ``checked``'s evaluator, over all obstacles.

        ``tube``'s checked sets must have exactly the generators ``checked`` was built from.
        Gauge evaluators take one compiled pass (`_gauge_report`) when they can;
        ``compiled=False`` forces the NumPy reference.
        """
        problem = checked.problem
        fast = None if compiled is False else self._gauge_report(checked, tube, sel)
        if fast is not None:
            return fast
        # With the report's own proof hulls: the sets' outward-rounded box hulls at their
        # own centres (padded so that a pair apart there is apart in `verify`).
        report, hulls = _evaluate_report(problem.evaluator, tube, sel, self.dims)
        if problem.obstacle_index is None:
            return report
        return self._expand(report, problem.obstacle_index, checked.table, hulls)

    def _gauge_report(
        self, checked: Checked, tube: ReachTube, sel: NDArray[np.intp]
    ) -> CollisionReport | None:
        """Return `report` as one compiled pass (`zonoreach.adjust._kernels.gauge_report`),
        or None where it does not apply (constrained obstacles, no gauge table, no numba).

        The same report as the NumPy route (`_evaluate_report`, then `_expand`): ``v*``,
        duals and box proofs of every pair over all of the table's obstacles, the dual
        certificate checked for every evaluated pair whose box hulls are not apart.
        """
        ev = checked.problem.evaluator
        gauge = ev.gauge
        side = gauge._side if gauge is not None else checked.side
        K = sel.shape[0]
        if ev.lp is not None or side is None or side.K != K or not _kernels.available():
            return None
        table = checked.table
        keep = checked.problem.obstacle_index
        if keep is None:
            keep = np.arange(len(table.obstacles))
        sets: Sequence[Zonotope]
        i, j = self.dims
        if packed_generators(tube) is not None:  # the sets' centres are rows of its centers
            C, rows = tube.centers, sel
            sets = TubeSets(tube)  # (made only if the report is re-verified)
        else:
            sets = tube.sets
            C, rows = np.array([sets[k].center for k in sel.tolist()]), self._rows(K)
        normals: tuple[Any, ...]
        dens: tuple[Any, ...]
        obstacle: tuple[Any, ...]
        fast = checked.problem.__dict__.get("_fast_arrays")
        if gauge is not None and fast is not None and fast[0] is ev.skip and fast[1] is not None:
            # The problem's compiled evaluation holds these very arrays (`PlanProblem._fast`:
            # the normals, denominators by pair rows and obstacle centres of ``gauge``).
            # (``gauge._any_den0`` first: it completes a lazy problem's arrays in place,
            # and is that of every pair, where ``f[8]`` is the kept pairs')
            any0 = gauge._any_den0
            f = fast[1]
            normals, dens = (f[4], f[5]), (f[6], f[7], any0)
            obstacle = (f[3], side.G0, gauge._GO0, gauge._rO)
        elif gauge is not None:
            normals = (_kernels.plain(side.NR), _kernels.plain(gauge._NO))
            dens = (gauge._inv_flat, gauge._den0_flat, gauge._any_den0)
            obstacle = (gauge.obstacle_centers, side.G0, gauge._GO0, gauge._rO)
        else:  # no obstacle evaluated: box proofs only
            normals, dens, obstacle = _NO_PAIRS
            obstacle = (obstacle[0], side.G0, *obstacle[2:])
        G0 = side.G0
        v, grad, lam, proven, min_v, safe = _kernels.gauge_report(
            C, rows, i, j, side.radii, 2 * G0.shape[2] + 2, table.lo, table.hi, keep,
            *normals, *dens, *obstacle, CERT_TOL,
        )  # fmt: skip
        for a in (v, grad, lam, proven):
            a.setflags(write=False)
        fixed = not sel.flags.writeable and sel.dtype == np.intp  # `checked_steps`' own
        steps = sel if fixed else frozen(sel.astype(np.intp))
        has, method = table.methods(K, keep)  # the gauge's pairs: the columns ``keep``
        # The dataclass's fields as given (its frozen ``__init__`` assigns nine; ``lam``, its
        # `DualRow` views, on first use: `CollisionReport.__getattr__`), and its cached
        # properties: ``disjoint`` is ``proven`` (the kernel proves a kept pair
        # only with ``v > 1 + CERT_TOL``, and the others have ``v = inf``: the property's
        # formula), ``safe`` and ``min_v`` the kernel's ``proven.all()`` and ``v.min()``.
        report = object.__new__(CollisionReport)
        report.__dict__.update(
            {"v": v, "grad": grad, "steps": steps,
             "_lam_rows": (lam, has, K), "method": method,
             "dims": self.dims, "_sets": sets, "_obstacles": table.obstacles,
             "_proven": proven, "disjoint": proven, "safe": bool(safe),
             "min_v": float(min_v)}
        )  # fmt: skip
        return report

    def _rows(self, K: int) -> NDArray[np.intp]:
        """Return ``0 .. K - 1`` (read-only), one array per ``K``."""
        hit = self._aranges.get(K)
        if hit is None:
            hit = self._aranges[K] = frozen(np.arange(K, dtype=np.intp))
        return hit

    def check(
        self, tube: ReachTube, sel: NDArray[np.intp], table: ObstacleTable
    ) -> CollisionReport:
        """Return `check_tube` of ``tube``'s sets ``sel``; far obstacles by box hulls, in batch."""
        i, j = self.dims
        lo_R, hi_R = set_hulls(tube.sets, sel, self.dims)
        c = np.array([tube.sets[int(k)].center for k in sel])[:, [i, j]]
        keep = table.near((hi_R - lo_R) / 2.0, c, c)
        sub = table.obstacles if keep is None else tuple(table.obstacles[o] for o in keep)
        report = check_tube(tube, sub, self.dims, steps=sel, backend=self.backend)
        return self._expand(report, keep, table)

    def same_generators(self, checked: Checked, tube: ReachTube, sel: NDArray[np.intp]) -> bool:
        """Return whether ``tube``'s checked sets have the generators ``checked`` was built from."""
        origin = checked.origin
        if origin is not None and origin[0] is tube and origin[1] is sel:
            return True  # its very tube and steps (a frozen tube: the same generators)
        sets = tube.sets
        return all(
            sets[k].generators is g or _same(sets[k].generators, g)
            for k, g in zip(sel.tolist(), checked.sources, strict=True)
        )

    def _expand(
        self,
        report: CollisionReport,
        keep: NDArray[np.intp] | None,
        table: ObstacleTable,
        hulls: tuple[FloatArray, FloatArray] | None = None,
    ) -> CollisionReport:
        """Return ``report`` (over the obstacles ``keep``) over all of ``table``'s obstacles.

        The others were proven apart by box hulls (`ObstacleTable.near`): ``inf``, method
        "box", which `CollisionReport.verify` re-checks. Their proof is re-made on the
        report's own sets (outward-rounded box hulls), so a pair that `near` let through
        by rounding is never called disjoint. ``hulls``: those box hulls, (K, 2) each,
        when the caller has them.
        """
        if keep is None:
            return report
        obs = table.obstacles
        K, O = report.v.shape[0], len(obs)
        v = np.full((K, O), np.inf)
        grad = np.zeros((K, O, 2))
        method = np.full((K, O), "box", dtype="<U5")
        v[:, keep], grad[:, keep], method[:, keep] = report.v, report.grad, report.method
        lo_R, hi_R = (
            hulls if hulls is not None else set_hulls(report._sets, report.steps, report.dims)
        )
        proven = np.any((lo_R[:, None] > table.hi[None]) | (table.lo[None] > hi_R[:, None]), axis=2)
        proven[:, keep] = report.disjoint
        lam: list[list[FloatArray | None]] = [[None] * O for _ in range(K)]
        for k in range(K):
            row = lam[k]
            for j, o in enumerate(keep.tolist()):
                row[o] = report.lam[k][j]
        return CollisionReport(
            v=readonly(v),
            grad=readonly(grad),
            steps=report.steps,
            lam=tuple(tuple(row) for row in lam),
            method=method,
            dims=report.dims,
            _sets=report._sets,
            _obstacles=obs,
            _proven=frozen(proven),
        )

    # ------------------------------------------------------------------ R_0
    def r0_contact(self, x: FloatArray, G0: FloatArray, table: ObstacleTable) -> str | None:
        """Return why ``R_0 = <x, G0>`` is not proven apart from every obstacle (None: it is).

        A box-hull test clears most obstacles, in batch; the rest get the exact gauge (or LP).
        """
        if not table.obstacles:
            return None
        c = x.take(self._ij)
        plane = self._r0_plane  # G0's position rows and box radii (the filter's G0: fixed)
        if plane is None or plane[0] is not G0:
            G = G0[list(self.dims)]
            plane = self._r0_plane = (G0, G, np.abs(G).sum(axis=1))
        G, r = plane[1], plane[2]
        if _kernels.available():  # the NumPy lines below as one compiled call
            idx = _kernels.near_box(c, r, table.lo, table.hi)
        else:
            idx = np.flatnonzero(~_apart((c - r)[None], (c + r)[None], table.lo, table.hi)[0])
        if not idx.shape[0]:
            return None
        # The evaluator depends on G0 and the obstacles only: the last one is reused (a
        # map's obstacles and the filter's G0 are the same objects step after step).
        key = idx.tobytes()
        hit = self._r0
        if hit is not None and hit[0] is table and hit[1] is G0 and hit[2] == key:
            ev = hit[3]
        else:
            ev = PairEvaluator([G], [table.obstacles[i] for i in idx], backend=self.backend)
            self._r0 = (table, G0, key, ev)
        v = ev.values(c[None, :])[0][0]
        if np.all(v > 1.0 + CERT_TOL):
            return None
        j = int(np.argmin(v))
        return (
            f"R_0 meets obstacle {int(idx[j])} (v* {float(v[j]):.3f} <= 1): the robot is in "
            "collision or closer to it than x0_halfwidth"
        )


def set_hulls(
    sets: Sequence[Zonotope], steps: NDArray[np.intp], dims: tuple[int, ...]
) -> tuple[FloatArray, FloatArray]:
    """Return the outward-rounded box hulls ``lo``, ``hi`` (K, 2) of ``sets[steps]`` in ``dims``.

    `zonoreach.adjust.collision._box_hull` of every projected set at once, with the pad of
    the widest set (at least each one's pad, so a pair proven apart here is proven apart
    by `CollisionReport.verify` too).
    """
    d = list(dims)
    chosen = [sets[int(k)] for k in steps]
    c = np.array([S.center for S in chosen])[:, d]
    r = np.array([np.abs(S.generators[d]).sum(axis=1) for S in chosen]).reshape(len(chosen), 2)
    width = max((S.generators.shape[1] for S in chosen), default=0)
    return _outward(c - r, c + r, width)
