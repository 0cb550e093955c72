"""The fit every reach model shares: assumptions tested, regression, error bounds (SPEC §3d).

A reach model regresses next states ``Y`` (increments on translation-invariant
coordinates) on features ``Phi`` of the regressors ``Z = [x_rest; u]`` (``Phi = [1; Z]``
for the affine model, monomials for the lifted one), and bounds what the fit gets wrong
by residual bounds at the samples (`residual_bounds`), the noise and a Lipschitz term
``L rho``. `fit_regression` does
this once for every model, and first tests the assumptions that soundness rests on
against the data (each failure is a ValueError that names the assumption):

* **enough samples**: at least `MIN_SAMPLES_PER_PARAMETER` transitions per fitted
  coefficient of one state coordinate;
* **excitation**: no feature is constant over the data (e.g. constant inputs), and the
  features are not linearly dependent on the data (the coefficients are identifiable);
* **translation invariance** (`check_translation_invariance`): the coordinates declared
  invariant must not explain the increments;
* **heading normalisation** (`check_heading_normalisation`): a model that normalises the
  heading vector must not be fitted to data showing that the successors' heading norm
  follows the predecessors' (a heading propagated by a rotation);
* **continuous states** (`check_wrapped_angles`, every model's fit prologue): no state
  coordinate may jump by a whole turn (an angle wrapped to one period), which no
  Lipschitz model of the map can follow.

Residual bounds (`residual_bounds`)
-----------------------------------
A residual ``e_i = Y_i - M Phi_i = r(z_i) + w_i`` holds a noise draw. Assuming (W) every
draw lies in the box ``[w_lo, w_hi]`` of W and (L) ``|r_k(z) - r_k(z')| <= L_k
||z - z'||_2``, every sample i gives ``r_k(z_j) in [e_ik - w_hi,k - L_k d_ij, e_ik -
w_lo,k + L_k d_ij]``; the intersection over the nearest samples is ``[D_j, U_j]``. A query
within ``rho`` of its nearest sample j then has ``r(z) in [D_j - L rho, U_j + L rho]``,
and a step adds W once (before, the residual box ``box(E) ⊕ (-W)`` and then W counted
the noise three times). The paper form (``L`` of ``f``, not of ``r``) keeps the
sample's own interval ``[e_j - w_hi, e_j - w_lo]``, which needs no L.

The Lipschitz estimate (`sound_lipschitz`)
------------------------------------------
``L_k`` is the chord estimate of `lipschitz_constants` (pairs far enough apart for the
noise), raised to `LOWER_BOUND_FACTOR` times the noise-net chord maxima of
`lipschitz_lower_bounds` where those are larger: under (W) no Lipschitz constant of
``r_k`` is below them, and unlike long chords they see a residual that is steeper at
short range. Where they exceed the chord estimate more than `JUMP_RATIO` times, the
residual jumps at short range (a hidden state) and the chord estimate stays; the
held-out margin carries the jumps. Either way ``L_k`` is at least `LOWER_BOUND_FACTOR`
times the noise-net maxima of the chords `FAR_FRACTION` of the median spacing long or
longer: only the short chords may be left to the margin.
`zonoreach.datadriven.LiftedReach` multiplies the chord or lower estimate (not that
floor) by `FINITE_SAMPLE_FACTOR`: both are maxima over finitely many chords, and they
under-estimate most where the data are sparsest, which is where the residual of a fitted
model is steepest (the edges of the data); the held-out rule below cannot see it there,
because it sees a residual only through one noise draw, which rarely sits at a corner of
W.

Finite data (`held_out_check`)
------------------------------
``L`` and the covering radius are sampled estimates: a maximum over finitely many pairs
can only under-estimate. So the fit audits itself on data it has not seen: the
trajectories are split in two halves (even and odd trajectory ids; one trajectory: its
first and second half), the model is fitted on each half, and every transition of the
other half is tested against that fit's one-step bounds, global
``e_j in [min D + w_lo - L rho_j, max U + w_hi + L rho_j]`` and local
``e_j in [D_i + w_lo - L rho_j, U_i + w_hi + L rho_j]`` (``e_j`` its residual, ``i`` the
half's nearest regressor sample, ``rho_j`` its distance). The largest shortfall per state
coordinate, times `HELD_OUT_FACTOR`, is added to the final model's bounds (``margin``
and ``local_margin``: the documented inflation rule), and the largest
held-out distance ``rho_j`` at which the bound was checked is the radius up to which
`zonoreach.datadriven.TubeCoverage` calls a query covered.

The regressor metric (`choose_regressor_scale`)
-----------------------------------------------
Every function here measures regressor distances in the coordinates of the ``Z`` it is
given. `zonoreach.datadriven.LiftedReach` passes ``Lambda Z`` with a diagonal
``Lambda > 0`` chosen from the data: (L) then reads ``|r_k(z) - r_k(z')| <= L_k
||Lambda (z - z')||_2``, L, the residual bounds, the covering radius and the held-out
check are all in that metric, and the argument above holds verbatim in the coordinates
``Lambda z``. `choose_regressor_scale` searches ``Lambda`` by its held-out one-step score
(`held_out_score`), starting from (and never scoring worse than) the identity.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from zonoreach._validation import FloatArray, as_nonnegative_float, as_vector, readonly
from zonoreach.datadriven.estimates import (
    NN_FRACTION,
    _median_nn_distance,
    _noise_min_dist,
    covering_radius,
    lipschitz_constants,
    lipschitz_lower_bounds,
)
from zonoreach.sets import Zonotope

__all__ = [
    "HELD_OUT_FACTOR",
    "FAR_FRACTION",
    "FINITE_SAMPLE_FACTOR",
    "JUMP_RATIO",
    "LOWER_BOUND_FACTOR",
    "MIN_SAMPLES_PER_PARAMETER",
    "RegressionFit",
    "SAMPLES_PER_REGRESSOR",
    "SPACING_REFERENCE",
    "SPARSE_DATA_CHOICES",
    "SparseDataWarning",
    "check_density",
    "check_sparse_data",
    "trilinear_features",
    "bilinear_features",
    "check_heading_normalisation",
    "check_wrapped_angles",
    "default_features",
    "check_translation_invariance",
    "choose_regressor_scale",
    "find_heading",
    "heading_norm_verdict",
    "fit_regression",
    "held_out_check",
    "held_out_score",
    "residual_bounds",
    "sample_spacing",
    "sound_lipschitz",
    "spacing_factor",
]

#: The noise-net chord maxima (`lipschitz_lower_bounds`) subtract the largest possible
#: noise difference from every chord, so they sit below the true constant; the sound fit
#: raises ``L`` to this multiple of them where they exceed the chord estimate.
LOWER_BOUND_FACTOR = 1.15
#: Noise-net short-range slopes more than this many times the chord estimate are not a
#: Lipschitz residual's (a hidden state, noise beyond W): the chord estimate is kept and
#: the held-out margin carries the rest.
JUMP_RATIO = 3.5
#: Whatever the jump rule decides, ``L`` is never below `LOWER_BOUND_FACTOR` times the
#: noise-net slopes of the chords at least this fraction of the median nearest-neighbour
#: distance long: at those lengths (the scale at which ``L rho`` is used) the data
#: contradict any smaller constant; only shorter chords, where a hidden state's jumps make
#: the slopes unbounded, are left to the held-out margin.
FAR_FRACTION = 0.5
#: Both estimates are maxima over the chords of finitely many samples, so they can only
#: under-estimate: few chords lie along the steepest direction, and fewest where the data
#: are sparse, at the edges of the data, where a fitted residual is steepest. Where the
#: residual is the small remainder of a rich feature fit, its change between nearby
#: samples is of the order of the noise, and the estimate falls far short:
#: `zonoreach.datadriven.LiftedReach` multiplies its L by this factor (the documented
#: finite-sample rule, module doc). Measured on lag-bicycle (LiftedReach with its
#: features), against the constant of 3000 noise-free transitions: the estimate is 0.13
#: to 1.0 of it with 600 samples and 0.24 to 1.0 with 300. In one-step sets from fresh
#: points with the noise at every corner of W (benchmarks/corner_seeds.py), x2 still
#: missed on 1 of 20 data sets of 600 samples and 3 of 10 of 300; x3 misses on none of
#: them (with 200 samples, on 1 of 5). The affine residual of
#: `zonoreach.datadriven.LipschitzReach` changes by far more than the noise between
#: samples; its estimate is 0.98 to 1.16 of that constant on three family robots (and
#: above it where the noise dominates), so it keeps the factor 1.
FINITE_SAMPLE_FACTOR = 3.0
#: `FINITE_SAMPLE_FACTOR` was calibrated on data whose `sample_spacing` is at most this
#: (the family's sparsest: lag-bicycle and lag-unicycle with 300 samples, 0.18); sparser
#: data get the factor raised in proportion (`spacing_factor`). A robot with six
#: regressors (an input delay), 600 samples, spacing 0.245, missed with the factor 3 on
#: 1 of 14 data sets (and on 2 of 8 with 400 samples, 2 of 4 with 300); with the
#: proportional factor (about 4.1 to 4.8 there) on none (docs' guarantee page).
SPACING_REFERENCE = 0.18
#: Transitions needed per fitted coefficient of one state coordinate.
MIN_SAMPLES_PER_PARAMETER = 10
#: The held-out shortfall is multiplied by this before it inflates the Lipschitz box.
HELD_OUT_FACTOR = 2.0
#: A feature whose spread over the data is below this fraction of its magnitude is constant.
CONSTANT_FEATURE = 1e-9
#: Features whose scaled singular values fall below this fraction are linearly dependent.
DEPENDENT_FEATURES = 1e-9
#: The invariant coordinates may shrink the residuals' RMS by at most this fraction ...
INVARIANCE_SHARE = 0.5
#: ... or by at most this many noise half-widths.
INVARIANCE_NOISE = 4.0
#: Informative transitions needed to decide the heading normalisation.
HEADING_SAMPLES = 5
#: Nearest samples (the sample itself included) whose bounds `residual_bounds` intersects.
NEIGHBOURS = 32
#: `choose_regressor_scale`: a move multiplies one regressor's scale by this factor ...
SCALE_STEP = 2.0
#: ... keeping the largest scale at most this many times the smallest ...
SCALE_RANGE = 16.0
#: ... and is taken when it cuts the held-out score by more than this (log units).
SCALE_GAIN = 1e-3
#: A candidate's held-out shortfall may exceed neither this multiple of the identity's
#: nor one noise width (``w_hi - w_lo``), per state coordinate.
SCALE_SHORTFALL = 2.0
#: Training samples per held-out half the search scores with (an even subsample beyond).
SCALE_SAMPLES = 150
#: Scores the search computes at most (the identity's included).
SCALE_EVALUATIONS = 16
#: Samples whose inputs `choose_regressor_scale` moves to the input range's corners.
SCALE_CORNERS = 150
#: `zonoreach.datadriven.LiftedReach.fit` scores query boxes of half-width this fraction
#: of the data's range on the state regressors (the inputs: ``input_halfwidth``).
SCALE_BOX = 0.02


@dataclass(frozen=True, eq=False)
class RegressionFit:
    """A fitted regression ``Y ≈ M Phi`` with its error bounds.

    Attributes
    ----------
    M : ndarray, shape (n, p)
    residual_lo, residual_hi : ndarray, shape (n,)
        ``I_lo``, ``I_hi``: the box of the residuals ``e_i = Y_i - M Phi_i`` (noise included).
    L : ndarray, shape (n,)
        Lipschitz estimates (residual, or ``f`` in the paper form).
    delta : float
        Covering radius of the regressor samples (largest nearest-neighbour distance).
    bound_lo, bound_hi : ndarray, shape (n,)
        (Properties.) ``B_lo``, ``B_hi``: the hull over the samples of `residual_bounds` (noise not
        included), so that ``r(z) in [B_lo - L rho, B_hi + L rho]`` for every ``z`` within
        ``rho`` of a sample (sound form). Paper form: ``[I_lo - w_hi, I_hi - w_lo]``.
    sample_lo, sample_hi : ndarray, shape (n, T)
        `residual_bounds` ``D``, ``U`` per sample (what local residual bounds take the
        hull of).
    local_margin : ndarray, shape (n,)
        Held-out inflation of the local residual bounds (`held_out_check`).
    margin : ndarray, shape (n,)
        Held-out inflation added to the Lipschitz box (`held_out_check`).
    radius : float
        Largest query distance at which the bound was checked (``>= delta``): coverage
        tolerance of the tubes.
    rules : tuple of str, length n
        What set each ``L_k``: ``"lower"`` or ``"chord"`` (`sound_lipschitz`),
        ``"chord"`` in the paper form, ``"user"`` for a user-supplied L.
    """

    M: FloatArray
    residual_lo: FloatArray
    residual_hi: FloatArray
    L: FloatArray
    delta: float
    margin: FloatArray
    radius: float
    sample_lo: FloatArray
    sample_hi: FloatArray
    local_margin: FloatArray
    rules: tuple[str, ...] = ()

    @property
    def bound_lo(self) -> FloatArray:
        """``B_lo``, the lower end of the hull of `residual_bounds` over the samples."""
        return np.asarray(self.sample_lo.min(axis=1))

    @property
    def bound_hi(self) -> FloatArray:
        """``B_hi``, the upper end of that hull."""
        return np.asarray(self.sample_hi.max(axis=1))


def _noise_halfwidth(W: Zonotope) -> FloatArray:
    return np.asarray(np.abs(W.generators).sum(axis=1))


def bilinear_features(d: int) -> tuple[tuple[int, ...], ...]:
    """Return the monomials ``1, z_i, z_i z_j`` (``i < j``) of ``d`` regressors.

    The default feature set of `zonoreach.datadriven.LiftedReach` for a generic black
    box: affine terms and every product of two distinct regressors (the bilinear
    couplings of a mobile robot, such as ``v cos psi``), and no squares (``cos^2 +
    sin^2 = 1`` would make them dependent on the constant for headings on the circle).

    Examples
    --------
    >>> bilinear_features(3)
    ((), (0,), (1,), (2,), (0, 1), (0, 2), (1, 2))
    """
    pairs = tuple((i, j) for i in range(d) for j in range(i + 1, d))
    return ((),) + tuple((i,) for i in range(d)) + pairs


def trilinear_features(d: int) -> tuple[tuple[int, ...], ...]:
    """Return `bilinear_features` of ``d`` regressors and every ``z_i z_j z_k`` (``i < j < k``).

    The products of three distinct regressors are the couplings a heading vector, a speed
    and a steering or turn input make together: a bicycle turns by about ``v delta`` per
    step, so its heading's successor ``cos(psi + v delta dt / L)`` needs ``sin psi v
    delta``, which no bilinear set holds. No repeated index, for the reason of
    `bilinear_features`.

    Examples
    --------
    >>> trilinear_features(3)
    ((), (0,), (1,), (2,), (0, 1), (0, 2), (1, 2), (0, 1, 2))
    >>> len(trilinear_features(4)), len(bilinear_features(4))
    (15, 11)
    """
    triples = tuple((i, j, k) for i in range(d) for j in range(i + 1, d) for k in range(j + 1, d))
    return bilinear_features(d) + triples


def default_features(d: int, n_samples: int) -> tuple[tuple[int, ...], ...]:
    """Return the default feature set of `zonoreach.datadriven.LiftedReach`.

    `trilinear_features` when the data can fit it in each held-out half
    (``n_samples >= 2 * MIN_SAMPLES_PER_PARAMETER * len(trilinear_features(d))``: the
    self-check fits each half on its own), else `bilinear_features`.

    Parameters
    ----------
    d : int
        Number of regressors ``z = [x_rest; u]``.
    n_samples : int
        Recorded transitions.

    Returns
    -------
    tuple of tuple of int

    Notes
    -----
    Measured on robots of the test suite fitted with 600 transitions and the default
    features (10-step tubes, `tests.datadriven.blackboxes`): a bicycle whose steering is
    an input and a unicycle whose turn rate falls with its speed kept 0 of 10 and 2 of 6
    random 10-step tubes within the data with the bilinear set, and every one with the
    trilinear set; on the unicycles without that coupling the two sets gave tube
    areas within 5 % of each other (docs' guarantee page).

    Examples
    --------
    >>> len(default_features(4, 300)), len(default_features(4, 299))
    (15, 11)
    """
    tri = trilinear_features(d)
    if n_samples >= 2 * MIN_SAMPLES_PER_PARAMETER * len(tri):
        return tri
    return bilinear_features(d)


def sample_spacing(Z: Any) -> float:
    """Return the median nearest-neighbour distance of the samples, each coordinate in
    units of its range.

    Parameters
    ----------
    Z : array_like, shape (d, T)
        Regressor samples (one per column). Each coordinate is divided by its range
        (``max - min``; a constant coordinate is left out), so the spacing does not depend
        on the regressors' units or on a diagonal regressor metric.

    Returns
    -------
    float
        The median, over the distinct samples, of the distance to the nearest other one
        (0 with fewer than two distinct samples). About ``T ** (-1 / d)`` for ``T``
        samples spread evenly over ``d`` regressors.

    Examples
    --------
    Eleven samples one tenth of the range apart:

    >>> round(sample_spacing(np.linspace(0.0, 5.0, 11)[None]), 12)
    0.1
    """
    pts = np.asarray(Z, dtype=float)
    if pts.ndim != 2:
        raise ValueError(f"Z must have shape (d, T), got {pts.shape}")
    span = np.ptp(pts, axis=1) if pts.shape[1] else np.zeros(pts.shape[0])
    keep = span > 0.0
    if not keep.any():
        return 0.0
    return _median_nn_distance(pts[keep] / span[keep, None])


def spacing_factor(Z: Any) -> float:
    """Return the finite-sample factor for regressor samples ``Z`` (d, T):
    ``FINITE_SAMPLE_FACTOR * max(1, sample_spacing(Z) / SPACING_REFERENCE)``.

    The chord estimates of ``L`` miss the steepest slope of a fitted residual most where
    the samples are farthest from the data's edges, and that gap grows with the spacing
    of the samples; the factor 3 was calibrated for spacings up to `SPACING_REFERENCE`
    and grows in proportion beyond it (`zonoreach.datadriven.LiftedReach.fit`'s default).

    Examples
    --------
    >>> spacing_factor(np.linspace(0.0, 1.0, 11)[None])      # spacing 0.1: dense enough
    3.0
    >>> round(spacing_factor(np.linspace(0.0, 1.0, 4)[None]), 6)   # spacing 1/3
    5.555556
    """
    return FINITE_SAMPLE_FACTOR * max(1.0, sample_spacing(Z) / SPACING_REFERENCE)


#: Below this many transitions per regressor, a fit with an estimated L is refused (a
#: ValueError, `check_density`) unless the caller passes ``sparse_data="allow"``: every
#: data set on which we saw a covered one-step set miss a true successor (lag-bicycle,
#: accel-unicycle, two-joint) had at most 60 per regressor, none with 100 or more (the
#: guarantee page's sweeps).
SAMPLES_PER_REGRESSOR = 100

#: Values of the fits' ``sparse_data`` keyword (`check_density`): ``"refuse"`` (the
#: default) raises on sparse data, ``"allow"`` fits them and warns (`SparseDataWarning`).
SPARSE_DATA_CHOICES = ("refuse", "allow")


def check_sparse_data(sparse_data: Any) -> str:
    """Return ``sparse_data`` if it is one of `SPARSE_DATA_CHOICES`, else raise a
    ValueError naming the argument (every fit's, `zonoreach.sim.make_model`'s).

    >>> check_sparse_data("allow")
    'allow'
    >>> check_sparse_data(True)
    Traceback (most recent call last):
    ...
    ValueError: sparse_data must be 'refuse' or 'allow', got True
    """
    if not isinstance(sparse_data, str) or sparse_data not in SPARSE_DATA_CHOICES:
        raise ValueError(f"sparse_data must be 'refuse' or 'allow', got {sparse_data!r}")
    return sparse_data


class SparseDataWarning(UserWarning):
    """The data are sparser than those on which the estimated error bounds were checked.

    `zonoreach.datadriven.LiftedReach.fit` and `zonoreach.datadriven.LipschitzReach.fit`
    (with ``L`` estimated) refuse a dataset with fewer than `SAMPLES_PER_REGRESSOR`
    transitions per regressor (a ValueError); with ``sparse_data="allow"`` they fit it
    and raise this warning instead. The fit is then returned as usual; its tubes rest on
    Lipschitz estimates that the edges of such data resolve poorly. Record more
    transitions, or state ``L`` yourself.
    """


def check_density(T: int, d: int, sparse_data: str = "refuse", stacklevel: int = 2) -> None:
    """Refuse (ValueError) or, with ``sparse_data="allow"``, warn (`SparseDataWarning`)
    when ``T < SAMPLES_PER_REGRESSOR * d``.

    Parameters
    ----------
    T : int
        Number of transitions.
    d : int
        Number of regressors.
    sparse_data : {"refuse", "allow"}, default "refuse"
        What sparse data get: a ValueError, or a warning and the fit as usual.
    stacklevel : int, default 2
        As `warnings.warn`'s would be in the caller (2: the caller's caller).

    Raises
    ------
    ValueError
        ``T < SAMPLES_PER_REGRESSOR * d`` and ``sparse_data="refuse"`` (the message
        names the counts and the ways out), or ``sparse_data`` not in
        `SPARSE_DATA_CHOICES`.

    Examples
    --------
    >>> check_density(500, 5)                   # 100 per regressor: enough
    >>> check_density(300, 5)
    Traceback (most recent call last):
    ...
    ValueError: enough samples per regressor: 300 transitions for 5 regressors, fewer than 100...
    >>> import warnings
    >>> with warnings.catch_warnings(record=True) as caught:
    ...     warnings.simplefilter("always")
    ...     check_density(300, 5, sparse_data="allow")
    >>> caught[0].category.__name__, str(caught[0].message)[:44]
    ('SparseDataWarning', 'sparse data: 300 transitions for 5 regressor')
    """
    check_sparse_data(sparse_data)
    need = SAMPLES_PER_REGRESSOR * d
    if T >= need:
        return
    counts = (
        f"{T} transitions for {d} regressors, fewer than {SAMPLES_PER_REGRESSOR} per "
        f"regressor ({need} needed)"
    )
    why = (
        "On robots this sparse the estimated Lipschitz constants under-estimated the "
        "residual's slope at the edges of the data, and covered one-step sets missed true "
        "successors on some data sets (docs: the guarantee page, 'The finite-sample factor')."
    )
    if sparse_data == "refuse":
        raise ValueError(
            f"enough samples per regressor: {counts}. {why} Record at least {need} "
            "transitions, state L yourself (L=, a bound you vouch for), or pass "
            "sparse_data='allow' to fit these data anyway (it then warns, "
            "SparseDataWarning, and the tubes are not guaranteed)"
        )
    warnings.warn(
        f"sparse data: {counts}. {why} Record at least {need} transitions, or state L yourself",
        SparseDataWarning,
        stacklevel=stacklevel + 1,
    )


def check_samples(T: int, p: int, what: str) -> None:
    """Raise ValueError unless ``T >= MIN_SAMPLES_PER_PARAMETER * p``."""
    need = MIN_SAMPLES_PER_PARAMETER * p
    if T < need:
        raise ValueError(
            f"enough samples: the dataset has {T} transitions for {p} coefficients per "
            f"state ({what}); the fit needs at least {MIN_SAMPLES_PER_PARAMETER} per "
            f"coefficient (T >= {need})"
        )


#: Periods of a wrapped angle that `check_wrapped_angles` looks for: radians and degrees.
ANGLE_PERIODS = (2.0 * math.pi, 360.0)
#: A transition wraps when its change is at least half a period and within this fraction
#: of a period of a whole number of turns.
WRAP_TOLERANCE = 0.1
#: ... and the coordinate's ordinary steps (the 95th percentile of ``|change|`` over the
#: other transitions) are below this fraction of a period.
WRAP_STEP_FRACTION = 0.05


def check_wrapped_angles(X_minus: FloatArray, X_plus: FloatArray) -> None:
    """Raise ValueError when a state coordinate looks like an angle wrapped to one period.

    A heading recorded as ``atan2(...)`` (or in ``[0, 2 pi)``, or in degrees) jumps by a
    whole turn when the robot turns across the cut, while its ordinary steps are small.
    The true map is then discontinuous in that coordinate: assumption (L) fails, and the
    fitted model's residual bounds grow to the size of the jump (the tubes, sound but a
    turn wide, are never covered). Flagged: a coordinate whose recorded values fit in one
    period (plus 2 %), with at least one transition that changes it by at least half a
    period and lies within `WRAP_TOLERANCE` of a period of a whole number of turns, and
    whose other transitions change it by less than `WRAP_STEP_FRACTION` of a period (95th
    percentile), for a period in `ANGLE_PERIODS`.

    Parameters
    ----------
    X_minus, X_plus : ndarray, shape (n, T)
        States before and after each transition.

    Raises
    ------
    ValueError
        Naming the coordinate, the period and the number of wrapping transitions.

    Examples
    --------
    >>> theta = np.linspace(3.0, 3.4, 5)                  # turning across +pi
    >>> wrapped = np.angle(np.exp(1j * theta))
    >>> check_wrapped_angles(wrapped[None, :-1], wrapped[None, 1:])
    Traceback (most recent call last):
    ...
    ValueError: continuous states: state coordinate 0 jumps by about 2 pi in 1 of 4 ...
    >>> check_wrapped_angles(theta[None, :-1], theta[None, 1:])   # unwrapped: fine
    """
    D = X_plus - X_minus
    both = np.concatenate([X_minus, X_plus], axis=1)
    span = np.ptp(both, axis=1)
    for k in range(D.shape[0]):
        for period, name in zip(ANGLE_PERIODS, ("2 pi", "360"), strict=True):
            if span[k] > 1.02 * period:
                continue
            turns = np.round(D[k] / period)
            wraps = (np.abs(D[k]) >= 0.5 * period) & (
                np.abs(D[k] - turns * period) <= WRAP_TOLERANCE * period
            )
            n_wraps = int(wraps.sum())
            if not n_wraps or n_wraps == D.shape[1]:
                continue
            step = float(np.percentile(np.abs(D[k, ~wraps]), 95))
            if step < WRAP_STEP_FRACTION * period:
                raise ValueError(
                    f"continuous states: state coordinate {k} jumps by about {name} in "
                    f"{n_wraps} of {D.shape[1]} transitions while 95 % of its other steps "
                    f"are below {step:.3g}: an angle wrapped to one period. The reach "
                    "models need states that change continuously: record the heading as "
                    "its (cos, sin) pair, or unwrap it along each trajectory "
                    "(numpy.unwrap)"
                )


def check_excitation(Phi: FloatArray, names: Sequence[str]) -> None:
    """Raise ValueError when a feature is constant or the features are dependent.

    The constant feature (named ``"1"``) is exempt from the first test.
    """
    spread = np.ptp(Phi, axis=1)
    scale = np.maximum(np.abs(Phi).max(axis=1), 1.0)
    for k, name in enumerate(names):
        if name != "1" and spread[k] <= CONSTANT_FEATURE * scale[k]:
            raise ValueError(
                f"input excitation: feature {name!r} is constant over the data "
                f"(value {Phi[k, 0]:.6g}); record transitions that vary it"
            )
    rms = np.sqrt(np.mean(Phi * Phi, axis=1))
    s = np.linalg.svd(Phi / np.maximum(rms, 1e-300)[:, None], compute_uv=False)
    if s[-1] <= DEPENDENT_FEATURES * s[0]:
        raise ValueError(
            f"input excitation: the features {list(names)} are linearly dependent on the "
            "data (their coefficients are not identifiable); record more varied "
            "transitions or drop a feature"
        )


def check_translation_invariance(
    Phi: FloatArray, Y: FloatArray, X_inv: FloatArray, W: Zonotope, inv: Sequence[int]
) -> None:
    """Raise ValueError when the invariant coordinates explain the increments.

    The regression is repeated with the invariant coordinates ``X_inv`` (k, T) as extra
    affine regressors. Under translation invariance they explain nothing but noise (and,
    for a model that does not fit exactly, what little of its mismatch happens to
    correlate with where the data were recorded); the data contradict it when they shrink
    the residuals' RMS of some state coordinate by more than `INVARIANCE_SHARE` and by
    more than `INVARIANCE_NOISE` noise half-widths.
    """
    if X_inv.shape[0] == 0:
        return
    T = Phi.shape[1]
    if T < MIN_SAMPLES_PER_PARAMETER * (Phi.shape[0] + X_inv.shape[0]):
        return  # too few samples to test; `check_samples` already holds for the model
    centred = X_inv - X_inv.mean(axis=1, keepdims=True)
    if not np.any(centred):
        return  # every transition at one position: nothing to test against
    w = _noise_halfwidth(W)
    E0 = Y - (Y @ np.linalg.pinv(Phi)) @ Phi
    aug = np.concatenate([Phi, centred], axis=0)
    E1 = Y - (Y @ np.linalg.pinv(aug)) @ aug
    w0 = np.sqrt(np.mean(E0 * E0, axis=1))
    w1 = np.sqrt(np.mean(E1 * E1, axis=1))
    gain = w0 - w1
    bad = np.flatnonzero((gain > INVARIANCE_SHARE * w0) & (gain > INVARIANCE_NOISE * w))
    if bad.size:
        i = int(bad[0])
        raise ValueError(
            f"invariant_dims {list(inv)} (translation invariance): the data contradict it; "
            f"the invariant coordinates cut the residual RMS of x{i} by {gain[i] / w0[i]:.0%} "
            f"({w0[i]:.3g} -> {w1[i]:.3g}); pass invariant_dims=()"
        )


def find_heading(X_minus: FloatArray, X_plus: FloatArray, rest: Sequence[int]) -> tuple[int, ...]:
    """Return the first pair of regressor states that holds a heading vector, or ().

    A pair ``(i, j)`` is a heading vector when every recorded state, before and after
    each transition, has ``hypot(x_i, x_j)`` within 0.1 of 1.
    """
    for a, i in enumerate(rest):
        for j in rest[a + 1 :]:
            ok = True
            for X in (X_minus, X_plus):
                if np.any(np.abs(np.hypot(X[i], X[j]) - 1.0) > 0.1):
                    ok = False
            if ok:
                return (int(i), int(j))
    return ()


def heading_norm_verdict(
    X_minus: FloatArray, X_plus: FloatArray, unit: Sequence[int], W: Zonotope
) -> str:
    """Return what the data say about the heading normalisation of the pair ``unit``.

    ``"renormalised"``: the successors' heading norm is 1 up to the noise whatever the
    predecessors'; ``"follows"``: it follows the predecessors' (a heading propagated by a
    rotation); ``"unknown"``: the data cannot tell. Only transitions whose predecessor
    norm is off 1 by more than twice the noise bound ``eta`` on the norm decide it; at
    least `HEADING_SAMPLES` of them are needed.
    """
    k = list(unit)
    w = W.center[k]
    eta = float(np.hypot(*(np.abs(w) + _noise_halfwidth(W)[k]))) + 1e-12
    before = np.hypot(X_minus[k[0]], X_minus[k[1]]) - 1.0
    after = np.hypot(X_plus[k[0]], X_plus[k[1]]) - 1.0
    informative = np.abs(before) > 2.0 * eta
    if int(np.count_nonzero(informative)) < HEADING_SAMPLES:
        return "unknown"
    return "follows" if np.any(np.abs(after[informative]) > eta) else "renormalised"


def check_heading_normalisation(
    X_minus: FloatArray, X_plus: FloatArray, unit: Sequence[int], W: Zonotope
) -> str:
    """Return `heading_norm_verdict`, raising ValueError when the data contradict ``unit``.

    A model with ``unit_dims`` normalises the heading vector of its regressors: sound
    when the system reads the heading only through its angle (``"renormalised"``), and,
    with the hedge of `LiftedReach`, when the data cannot tell (``"unknown"``). When the
    data show the successors' norm following the predecessors', the normalisation would
    put the model's sets where the system never goes: ValueError naming the assumption.
    """
    if not unit:
        return "renormalised"
    verdict = heading_norm_verdict(X_minus, X_plus, unit, W)
    if verdict == "follows":
        k = list(unit)
        after = np.abs(np.hypot(X_plus[k[0]], X_plus[k[1]]) - 1.0)
        raise ValueError(
            f"unit_dims {k} (heading normalisation): the data contradict it; successor "
            f"heading norms are off 1 by up to {after.max():.3g}, following the "
            "predecessors' (a heading propagated by a rotation); pass unit_dims=()"
        )
    return verdict


def _split(groups: Any, T: int) -> list[tuple[Any, Any]]:
    """Return the two (train, test) index pairs of the held-out check."""
    if groups is not None and np.unique(groups).shape[0] >= 2:
        even = np.asarray(groups) % 2 == 0
        a, b = np.flatnonzero(even), np.flatnonzero(~even)
    else:
        a, b = np.arange(T // 2), np.arange(T // 2, T)
    return [(a, b), (b, a)]


def _lipschitz(
    Z: FloatArray, values: FloatArray, min_dist: float | None, noise: FloatArray
) -> FloatArray:
    """Return `lipschitz_constants` of ``values``, noise-aware where the data allow it.

    The noise rule of `lipschitz_constants` divides the noise by a pilot estimate; a fit
    that is exact up to rounding (noise-free data) makes that pilot ~1e-16 and leaves no
    pair far enough apart. Then the data show no noise to guard against, and the estimate
    without the noise rule is used.
    """
    try:
        est = lipschitz_constants(Z, values, min_dist=min_dist, noise=noise)
    except ValueError as exc:
        if min_dist is not None or "no sample pair" not in str(exc):
            raise
        est = lipschitz_constants(Z, values)
    return np.asarray(est.L, dtype=float)


def residual_bounds(
    E: FloatArray,
    Z: FloatArray,
    W: Zonotope,
    L: FloatArray | None,
    *,
    neighbours: int = NEIGHBOURS,
) -> tuple[FloatArray, FloatArray]:
    """Return ``D``, ``U`` (n, T): bounds on the residual function at the samples.

    With ``e_i = r(z_i) + w_i`` (the residuals, noise included), ``w_i`` in the box
    ``[w_lo, w_hi]`` of W and ``|r_k(z) - r_k(z')| <= L_k ||z - z'||_2``, every sample i
    bounds ``r`` at every sample j:
    ``r_k(z_j) in [e_ik - w_hi,k - L_k d_ij, e_ik - w_lo,k + L_k d_ij]``
    (``d_ij = ||z_i - z_j||_2``). `residual_bounds` intersects these intervals over the
    ``neighbours`` nearest samples of ``z_j`` and the sample itself (any subset is sound);
    neighbours with other noise draws make the interval much narrower than the sample's
    own ``[e_j - w_hi, e_j - w_lo]``, so the noise is not counted again in the bound of r.

    ``L=None`` (no Lipschitz bound to rely on, e.g. the paper form): only the sample's
    own interval, which needs no L. An empty intersection means the data contradict L or
    W near that sample; there the sample's own interval is kept (the bound without L).

    Parameters
    ----------
    E : ndarray, shape (n, T)
        Residuals ``Y - M Phi``.
    Z : ndarray, shape (d, T)
        Regressor samples.
    W : Zonotope
        Noise set (its box per coordinate is used).
    L : ndarray, shape (n,), or None
        Lipschitz bounds of the residual function per unit of ``||dz||_2``.
    neighbours : int, default `NEIGHBOURS`
        Nearest samples intersected per sample.

    Returns
    -------
    D, U : ndarray, shape (n, T)
        ``r_k(z_j) in [D_kj, U_kj]`` given L and W.
    """
    n, T = E.shape
    noise = W.interval()
    w_lo, w_hi = noise.lo, noise.hi
    own_lo = E - w_hi[:, None]
    own_hi = E - w_lo[:, None]
    k = min(int(neighbours), T)
    if L is None or k <= 1:
        return own_lo, own_hi
    dist, idx = cKDTree(Z.T).query(Z.T, k=k)
    slack = np.asarray(L, dtype=float)[:, None, None] * np.asarray(dist)[None]  # (n, T, k)
    near = E[:, idx]  # (n, T, k)
    lo = np.maximum((near - slack).max(axis=2) - w_hi[:, None], own_lo)
    hi = np.minimum((near + slack).min(axis=2) - w_lo[:, None], own_hi)
    empty = lo > hi
    if np.any(empty):
        lo = np.where(empty, own_lo, lo)
        hi = np.where(empty, own_hi, hi)
    return lo, hi


def sound_lipschitz(
    Z: FloatArray,
    E: FloatArray,
    W: Zonotope,
    min_dist: float | None = None,
    rules: Sequence[str] | None = None,
    factor: float = 1.0,
) -> tuple[FloatArray, tuple[str, ...]]:
    """Return the Lipschitz estimate (n,) of the residuals ``E`` of the sound form, and
    the rule that set each coordinate (module doc), times ``factor`` (the finite-sample
    rule: `FINITE_SAMPLE_FACTOR` for `zonoreach.datadriven.LiftedReach`).

    Per state coordinate k, with ``chord_k`` of `lipschitz_constants` (pairs far enough
    apart for the noise) and ``lower_k`` of `lipschitz_lower_bounds` (every chord net of
    the largest noise difference ``w_hi - w_lo``, a lower bound on every Lipschitz
    constant of ``r_k`` given W):

    * ``"lower"``: ``LOWER_BOUND_FACTOR * lower_k`` when it exceeds ``chord_k`` (the
      residual is steeper at short range than the chords far apart show, e.g. a curved
      ``r``);
    * ``"chord"``: ``chord_k`` otherwise, and also when ``lower_k > JUMP_RATIO *
      chord_k``: short-range jumps that no Lipschitz residual of the regressors makes
      (a hidden state); the held-out margin then carries them.

    Either way (after ``factor``) the estimate is raised to `LOWER_BOUND_FACTOR` times
    ``far_k``, the noise-net slopes of the chords at least `FAR_FRACTION` of the median
    nearest-neighbour distance long, where it is below it: the jump rule may ignore only
    the short chords. (A robot whose speed saturates, at 300 samples, set the jump rule
    off with a kink, not a jump, and kept an L the data refuted at the length it is used.)

    The estimate is never below `lipschitz_constants`' (the rule before the noise-net
    bound), so every bound built on it is at least as wide. ``rules`` (n,) given: apply
    them instead of deciding (the held-out halves repeat the full fit's decision).
    """
    chord = _lipschitz(Z, E, min_dist, _noise_halfwidth(W))
    noise = W.interval()
    eta = noise.hi - noise.lo
    lower = np.asarray(lipschitz_lower_bounds(Z, E, eta).L, dtype=float)
    raised = None if rules is None else np.array([r == "lower" for r in rules], dtype=bool)
    L, raised = _raise_to_lower(chord, lower, raised, factor)

    def far() -> FloatArray:
        far_dist = FAR_FRACTION * _median_nn_distance(Z)
        if far_dist <= 0.0:
            return lower
        return np.asarray(lipschitz_lower_bounds(Z, E, eta, min_dist=far_dist).L, dtype=float)

    L = _floor_at_far_chords(L, lower, far)
    return L, tuple("lower" if r else "chord" for r in raised.tolist())


def _raise_to_lower(
    chord: FloatArray,
    lower: FloatArray,
    raised: NDArray[np.bool_] | None = None,
    factor: float = 1.0,
) -> tuple[FloatArray, NDArray[np.bool_]]:
    """Return `sound_lipschitz`'s L (n,) from the chord estimate and the noise-net lower
    bound, and which coordinates the lower bound set (``raised``: given, else decided by
    the rule: ``LOWER_BOUND_FACTOR * lower > chord`` unless ``lower > JUMP_RATIO * chord``),
    times ``factor``; before the floor of `_floor_at_far_chords`."""
    if raised is None:
        raised = (LOWER_BOUND_FACTOR * lower > chord) & (lower <= JUMP_RATIO * chord)
    L = np.where(raised, np.maximum(LOWER_BOUND_FACTOR * lower, chord), chord)
    return factor * L, raised


def _floor_at_far_chords(
    L: FloatArray, lower: FloatArray, far: Callable[[], FloatArray]
) -> FloatArray:
    """Return ``L`` raised to ``LOWER_BOUND_FACTOR * far()`` where it is below (``far()``:
    the noise-net slopes of the chords at least `FAR_FRACTION` of the median spacing
    long). Those are at most ``lower`` (fewer chords), so the floor cannot bind where
    ``LOWER_BOUND_FACTOR * lower <= L``; then ``L`` is returned without the pass over the
    pairs that ``far()`` costs (every coordinate outside the jump rule's case)."""
    if np.all(LOWER_BOUND_FACTOR * lower <= L):
        return L
    return np.maximum(L, LOWER_BOUND_FACTOR * far())


def _even(count: int, cap: int) -> NDArray[np.intp]:
    """Indices of an even subsample of ``range(count)``: at most ``cap``, all if fewer."""
    return np.linspace(0, count - 1, min(cap, count)).round().astype(np.intp)


def _halves(
    Phi: FloatArray, Y: FloatArray, Z: FloatArray, W: Zonotope, groups: Any, cap: int | None
) -> list[tuple[FloatArray, FloatArray, FloatArray, FloatArray]]:
    """Return per held-out half ``(Z_train, E_train, Z_test, e_test)``: the regressors and
    residuals of the half's own fit on its samples and on the other half's.

    ``cap``: at most that many training samples per half (and as many test samples), an
    even subsample (`choose_regressor_scale`); None: all.
    """
    p, T = Phi.shape[0], Y.shape[1]
    out = []
    for train, test in _split(groups, T):
        if train.size < p + 2 or test.size == 0:
            continue
        Pt, Yt = Phi[:, train], Y[:, train]
        Mt = (Yt - W.center[:, None]) @ np.linalg.pinv(Pt)
        Et = Yt - Mt @ Pt
        e = Y[:, test] - Mt @ Phi[:, test]
        Zt, Zq = Z[:, train], Z[:, test]
        if cap is not None:
            keep, ask = _even(train.size, cap), _even(test.size, cap)
            Zt, Et, Zq, e = Zt[:, keep], Et[:, keep], Zq[:, ask], e[:, ask]
        out.append((Zt, Et, Zq, e))
    return out


def _score_halves(
    halves: list[tuple[FloatArray, FloatArray, FloatArray, FloatArray]],
    W: Zonotope,
    scale: FloatArray,
    min_dist: float | None,
    box: FloatArray | None = None,
    factor: float = FINITE_SAMPLE_FACTOR,
) -> tuple[float, FloatArray]:
    """Return `held_out_score` ``(score, shortfall)`` of the metric ``diag(scale)``
    (the reference: `sound_lipschitz`, `residual_bounds` and a k-d tree per half)."""
    noise = W.interval()
    w_lo, w_hi = noise.lo[:, None], noise.hi[:, None]
    n = W.dim
    short = np.zeros(n)
    widths = []
    lam = np.asarray(scale, dtype=float)[:, None]
    reach = 0.0 if box is None else float(np.linalg.norm(lam[:, 0] * box))
    for Zt, Et, Zq, e in halves:
        Zs = Zt * lam
        try:
            Lt = sound_lipschitz(Zs, Et, W, min_dist, factor=factor)[0]
        except ValueError:
            continue  # too few distinct samples in the half, as `held_out_check`
        b_lo, b_hi = residual_bounds(Et, Zs, W, Lt)
        rho, nn = cKDTree(Zs.T).query((Zq * lam).T, k=1)
        rho = np.asarray(rho, dtype=float)
        slack = Lt[:, None] * rho[None, :]
        lo = b_lo[:, nn] + w_lo - slack
        hi = b_hi[:, nn] + w_hi + slack
        short = np.maximum(short, np.maximum(np.maximum(lo - e, e - hi), 0.0).max(axis=1))
        wide = 2.0 * Lt[:, None] * (rho + reach)[None, :]  # the box's radius bound
        widths.append((b_hi[:, nn] - b_lo[:, nn] + (w_hi - w_lo) + wide).mean(axis=1))
    return _log_volume(widths, short)


def _log_volume(widths: list[FloatArray], short: FloatArray) -> tuple[float, FloatArray]:
    """`held_out_score` from the halves' mean bound widths (n,) and the shortfall (n,):
    ``sum_k log(mean width_k + 2 HELD_OUT_FACTOR short_k)`` (``inf`` with no half)."""
    if not widths:
        return math.inf, short
    size = np.mean(widths, axis=0) + 2.0 * HELD_OUT_FACTOR * short
    return float(np.sum(np.log(np.maximum(size, 1e-300)))), short


class _PairScorer:
    """`_score_halves` of one held-out half, its pairwise differences computed once.

    The metric changes only the regressor distances: with the squared coordinate
    differences of every pair (train-train and test-train) and the residual differences
    stored, a candidate ``Lambda`` costs one weighted sum per pair and the maxima of
    `sound_lipschitz`, the neighbours of `residual_bounds` and the nearest samples of
    the held-out transitions, the same rules on the same pairs (tests compare the two).
    """

    def __init__(
        self,
        Zt: FloatArray,
        Et: FloatArray,
        Zq: FloatArray,
        e: FloatArray,
        W: Zonotope,
        factor: float = FINITE_SAMPLE_FACTOR,
    ) -> None:
        Zt, Et, Zq, e = (np.ascontiguousarray(a) for a in (Zt, Et, Zq, e))
        self.factor = factor  # `sound_lipschitz`'s
        self.D2 = (Zt[:, :, None] - Zt[:, None, :]) ** 2  # (d, T, T)
        self.Q2 = (Zq[:, :, None] - Zt[:, None, :]) ** 2  # (d, Tq, T)
        noise = W.interval()
        self.w_lo, self.w_hi = noise.lo[:, None], noise.hi[:, None]
        self.hw = _noise_halfwidth(W)
        self.AE = np.abs(Et[:, :, None] - Et[:, None, :])  # (n, T, T)
        self.AE_net = np.maximum(self.AE - (noise.hi - noise.lo)[:, None, None], 0.0)
        self.Et, self.e = Et, e
        # `_median_nn_distance` measures the distinct samples (a metric keeps them so).
        self.reps = np.unique(Zt.T, axis=0, return_index=True)[1]
        self.k = min(NEIGHBOURS, Zt.shape[1])

    def __call__(
        self, lam2: FloatArray, min_dist: float | None, reach: float = 0.0
    ) -> tuple[FloatArray, FloatArray] | None:
        """Return (mean bound width (n,), shortfall (n,)), None if `sound_lipschitz` raises."""
        dist = np.sqrt(np.einsum("k,kab->ab", lam2, self.D2))
        pos = dist > 0.0
        inv = np.divide(1.0, dist, out=np.zeros_like(dist), where=pos)
        n = self.AE.shape[0]
        ratio = (self.AE * inv).reshape(n, -1)  # 0 where dist = 0

        def chord(md: float) -> FloatArray | None:  # `_lipschitz_blocked` at min_dist md
            # The ratios are >= 0, so zeroing the excluded pairs leaves the maximum over
            # the retained ones (when there are any).
            valid = dist >= md if md > 0.0 else pos
            if not valid.any():
                return None
            return np.asarray((ratio * valid.reshape(-1)).max(axis=1))

        nn = 0.0  # `_median_nn_distance` of the distinct samples in this metric
        if self.reps.shape[0] >= 2:
            nn = float(np.median(np.where(pos, dist, np.inf)[self.reps][:, self.reps].min(axis=1)))
        if min_dist is not None:
            L = chord(min_dist)
        else:  # `lipschitz_constants`' rule: the pilot, then the noise's min_dist
            md = NN_FRACTION * nn
            L = chord(md)
            md_noise = None if L is None else _noise_min_dist(L, self.hw)
            if md_noise is not None and md_noise > md:
                final = chord(md_noise)
                L = L if final is None else final
        if L is None or not pos.any():
            return None
        net = (self.AE_net * inv).reshape(n, -1)
        lower = net.max(axis=1)

        def far() -> FloatArray:  # `sound_lipschitz`'s chords of FAR_FRACTION nn or more
            if FAR_FRACTION * nn <= 0.0:
                return lower
            return np.asarray((net * (dist >= FAR_FRACTION * nn).reshape(-1)).max(axis=1))

        L = _floor_at_far_chords(_raise_to_lower(L, lower, factor=self.factor)[0], lower, far)
        # `residual_bounds` over the k nearest samples (the sample itself included).
        Et, k = self.Et, self.k
        own_lo, own_hi = Et - self.w_hi, Et - self.w_lo
        if k > 1:
            idx = np.argpartition(dist, k - 1, axis=1)[:, :k]
            slack = L[:, None, None] * np.take_along_axis(dist, idx, axis=1)[None]
            near_e = Et[:, idx]
            b_lo = np.maximum((near_e - slack).max(axis=2) - self.w_hi, own_lo)
            b_hi = np.minimum((near_e + slack).min(axis=2) - self.w_lo, own_hi)
            empty = b_lo > b_hi
            b_lo, b_hi = np.where(empty, own_lo, b_lo), np.where(empty, own_hi, b_hi)
        else:
            b_lo, b_hi = own_lo, own_hi
        dq = np.sqrt(np.einsum("k,kab->ab", lam2, self.Q2))  # (Tq, T)
        nn = np.argmin(dq, axis=1)
        rho = dq[np.arange(dq.shape[0]), nn]
        slack2 = L[:, None] * rho[None, :]
        lo = b_lo[:, nn] + self.w_lo - slack2
        hi = b_hi[:, nn] + self.w_hi + slack2
        e = self.e
        short = np.maximum(np.maximum(lo - e, e - hi), 0.0).max(axis=1)
        wide = 2.0 * L[:, None] * (rho + reach)[None, :]  # as `_score_halves`
        width = b_hi[:, nn] - b_lo[:, nn] + (self.w_hi - self.w_lo) + wide
        return width.mean(axis=1), short


class _CornerCoverage:
    """The share of corner queries a metric's final model would call covered.

    The queries are samples with their inputs moved to every corner of the data's input
    range (`SCALE_CORNERS` samples, ``2^m`` corners each): where a filter's plans sit
    (full speed, full turn, braking at a bound), and where the data thin out. A query
    ``q`` counts as covered when ``dist(q) + ||Lambda box||`` (a bound on the covering
    radius of the box ``q +- box``) is at most the coverage tolerance of the final fit,
    ``max(delta, max_j rho_j)`` (the covering radius and the held-out radius of
    `held_out_check`, all samples, in the metric).
    """

    def __init__(self, Z: FloatArray, groups: Any, inputs: int) -> None:
        d, T = Z.shape
        self.Z = Z
        self.splits = _split(groups, T)
        self.C: FloatArray | None = None
        if 0 < inputs <= 4:
            base = Z[:, _even(T, SCALE_CORNERS)]
            lo, hi = Z[d - inputs :].min(axis=1), Z[d - inputs :].max(axis=1)
            queries = []
            for corner in range(2**inputs):
                Q = base.copy()
                for i in range(inputs):
                    Q[d - inputs + i] = hi[i] if (corner >> i) & 1 else lo[i]
                queries.append(Q)
            self.C = np.concatenate(queries, axis=1)

    def __call__(self, scale: FloatArray, box: FloatArray | None) -> float:
        if self.C is None:
            return 1.0
        lam = np.asarray(scale, dtype=float)[:, None]
        Zs = self.Z * lam
        tree = cKDTree(Zs.T)
        tol = float(covering_radius(Zs)) if Zs.shape[1] >= 2 else 0.0
        for train, test in self.splits:
            if train.size and test.size:
                rho, _ = cKDTree(Zs[:, train].T).query(Zs[:, test].T, k=1)
                tol = max(tol, float(np.max(rho)))
        near, _ = tree.query((self.C * lam).T, k=1)
        reach = 0.0 if box is None else float(np.linalg.norm(lam[:, 0] * box))
        return float(np.mean(np.asarray(near) + reach <= tol))


def _fast_score(
    scorers: list[_PairScorer],
    scale: FloatArray,
    min_dist: float | None,
    n: int,
    box: FloatArray | None = None,
) -> tuple[float, FloatArray]:
    """`_score_halves` by the `_PairScorer` of each half."""
    lam = np.asarray(scale, dtype=float)
    lam2 = lam**2
    reach = 0.0 if box is None else float(np.linalg.norm(lam * box))
    short = np.zeros(n)
    widths = []
    for scorer in scorers:
        out = scorer(lam2, min_dist, reach)
        if out is None:
            continue
        widths.append(out[0])
        short = np.maximum(short, out[1])
    return _log_volume(widths, short)


def held_out_score(
    Phi: FloatArray,
    Y: FloatArray,
    Z: FloatArray,
    W: Zonotope,
    scale: Any,
    *,
    min_dist: float | None = None,
    groups: Any = None,
    samples: int | None = None,
    box: Any = None,
    factor: float = FINITE_SAMPLE_FACTOR,
) -> tuple[float, FloatArray]:
    """Return the held-out one-step score of the regressor metric ``||diag(scale) dz||_2``,
    and the local bound's held-out shortfall (n,).

    The halves of `held_out_check`, each fitted on its own and its L estimated by
    `sound_lipschitz` in the scaled coordinates ``diag(scale) z``: every transition j of
    the other half gets the local one-step bound of `held_out_check`,
    ``[D_i + w_lo - L rho_j, U_i + w_hi + L rho_j]`` (``rho_j`` and ``i`` in the scaled
    metric); its shortfall is that of `held_out_check`. A step's query is a box, not a
    point: the width is scored for the box ``z_j +- box``, whose points are within
    ``rho_j + ||Lambda box||`` of sample i (the one-cell covering bound), so the
    width is ``U_i - D_i + w_hi - w_lo + 2 L (rho_j + ||Lambda box||)``; a metric
    that stretches the coordinates in which the queries are wide pays for it. Per state
    coordinate k, ``size_k`` is that width's mean over the
    held-out transitions plus twice the margin the fit would add for its shortfall
    (`HELD_OUT_FACTOR` times it, on both sides); the score is ``sum_k log size_k``, the
    log-volume of the mean one-step error box (unit-free: no coordinate's units weigh
    more than another's). Smaller is tighter.

    Parameters
    ----------
    Phi, Y, Z, W, min_dist, groups
        As in `fit_regression` (``Z`` unscaled).
    scale : array_like, shape (d,)
        The metric's diagonal ``Lambda`` (positive).
    samples : int, optional
        At most this many training (and test) samples per half, an even subsample.
    box : array_like, shape (d,), optional
        Half-widths of the query boxes (unscaled regressor units; default: points).
    factor : float, default `FINITE_SAMPLE_FACTOR`
        Multiplies each half's estimated L (`sound_lipschitz`), as the fit does.

    Returns
    -------
    score : float
        ``inf`` when no half could be scored.
    shortfall : ndarray, shape (n,)
    """
    d = Z.shape[0]
    halves = _halves(Phi, Y, Z, W, groups, samples)
    hbox = None if box is None else as_vector(box, "box", d)
    return _score_halves(halves, W, as_vector(scale, "scale", d), min_dist, hbox, factor)


def choose_regressor_scale(
    Phi: FloatArray,
    Y: FloatArray,
    Z: FloatArray,
    W: Zonotope,
    *,
    min_dist: float | None = None,
    groups: Any = None,
    box: Any = None,
    inputs: int = 0,
    factor: float = FINITE_SAMPLE_FACTOR,
) -> FloatArray:
    """Return ``Lambda`` (d,), the diagonal of the regressor metric, chosen from the data.

    The bound's term ``L rho`` measures distances in regressor space, whose coordinates
    (a heading, a speed, a turn rate) the residual changes with at very different rates;
    one isotropic norm makes ``L`` the steepest direction's slope and ``rho`` every
    direction's spacing. A diagonal metric ``||Lambda dz||_2`` weighs them apart.

    Coordinate descent from the identity: each move multiplies one regressor's scale by
    `SCALE_STEP` or divides it (the largest scale at most `SCALE_RANGE` times the
    smallest), scored by `held_out_score` (`SCALE_SAMPLES` training samples per half,
    query boxes of half-widths ``box``), and is taken when it cuts the score by more
    than `SCALE_GAIN` **and** passes the held-out soundness check: on no state
    coordinate may fresh transitions leave the candidate's one-step bound by more than
    `SCALE_SHORTFALL` times they leave the identity's, or by more than one noise width
    ``w_hi - w_lo`` (a metric whose bound needs a larger held-out margin than today's
    is never chosen), and the coverage check: the final model's coverage tolerance
    (covering and held-out radius, in the metric) must cover at least as many queries
    at the corners of the input range as the identity's (`_CornerCoverage`: a metric
    that stretches the inputs can leave the filter's braking and full-turn plans
    uncovered where the data thin out). At most `SCALE_EVALUATIONS` scores, computed
    from the pairwise differences stored once (`_PairScorer`, equal to
    `held_out_score`). The identity is the first candidate, so the result never scores
    worse than it.

    The metric changes no assumption of the bound, only the norm it is stated in:
    ``|r_k(z) - r_k(z')| <= L_k ||Lambda (z - z')||_2`` with ``L_k`` estimated by the
    same rules in the scaled coordinates, and the covering radii measured there too.

    Parameters
    ----------
    Phi, Y, Z, W, min_dist, groups
        As in `fit_regression` (``Z`` unscaled).
    box : array_like, shape (d,), optional
        Half-widths of the query boxes the score assumes (`held_out_score`).
    inputs : int, default 0
        The last ``inputs`` regressors are inputs (for the coverage check; 0: none).
    factor : float, default `FINITE_SAMPLE_FACTOR`
        The fit's finite-sample factor of L (`held_out_score`).

    Returns
    -------
    ndarray, shape (d,)
        Positive scales (the identity when nothing scores better).
    """
    d = Z.shape[0]
    logs = np.zeros(d)
    halves = _halves(Phi, Y, Z, W, groups, SCALE_SAMPLES)
    if not halves:
        return np.ones(d)
    scorers = [_PairScorer(*half, W, factor) for half in halves]
    hbox = None if box is None else as_vector(box, "box", d)
    best, short0 = _fast_score(scorers, np.ones(d), min_dist, W.dim, hbox)
    coverage = _CornerCoverage(Z, groups, inputs)
    cover0 = coverage(np.ones(d), hbox)
    if not math.isfinite(best):
        return np.ones(d)
    noise = W.interval()
    allowed = np.maximum(SCALE_SHORTFALL * short0, noise.hi - noise.lo) * (1.0 + 1e-9)
    span = math.log(SCALE_RANGE, SCALE_STEP)
    budget = SCALE_EVALUATIONS - 1
    improved = True
    while improved and budget > 0:
        improved = False
        for k in range(d):
            for sign in (1.0, -1.0):
                moved = False
                while budget > 0:
                    trial = logs.copy()
                    trial[k] += sign
                    if trial.max() - trial.min() > span + 1e-9:
                        break
                    budget -= 1
                    score, short = _fast_score(scorers, SCALE_STEP**trial, min_dist, W.dim, hbox)
                    if (
                        score < best - SCALE_GAIN
                        and np.all(short <= allowed)
                        and coverage(SCALE_STEP**trial, hbox) >= cover0
                    ):
                        logs, best, moved, improved = trial, score, True, True
                    else:
                        break
                if moved:
                    break  # no need to try the other direction
    return np.asarray(SCALE_STEP**logs, dtype=float)


def held_out_check(
    Phi: FloatArray,
    Y: FloatArray,
    Z: FloatArray,
    W: Zonotope,
    *,
    lipschitz: str,
    L: FloatArray | None,
    min_dist: float | None,
    groups: Any,
    rules: Sequence[str] | None = None,
    factor: float = 1.0,
) -> tuple[FloatArray, float, FloatArray]:
    """Return the held-out shortfalls (n,) of the global and of the local bound, and the
    largest held-out distance (module doc): ``(shortfall, radius, local_shortfall)``.

    Each held-out residual ``e_j`` is tested against two one-step bounds of the fit on
    the other half, with ``rho_j`` the distance from its regressor ``z_j`` to the half's
    nearest sample ``i``, ``[D, U]`` the half's `residual_bounds` and ``[w_lo, w_hi]`` the
    box of W:

    * global: ``[min D + w_lo - L rho_j, max U + w_hi + L rho_j]`` (the hull over all
      samples, ``Z_L`` of `zonoreach.datadriven.LipschitzReach` and of a
      `zonoreach.datadriven.LiftedReach` without local residual bounds);
    * local: ``[D_i + w_lo - L rho_j, U_i + w_hi + L rho_j]``. Every local bound a step
      uses at ``z_j`` contains it (`zonoreach.datadriven.lifted.local_residual_hull` of
      a regressor box that holds ``z_j`` includes sample i, with a covering radius at
      least ``rho_j``), so the check audits the tightest of them.

    ``L`` None: each half estimates its own L as the final fit does on all the data
    (`sound_lipschitz` in the sound form, with the final fit's ``rules`` if given, and
    its ``factor``); otherwise ``L`` is used on both halves.
    """
    n, T = Y.shape
    p = Phi.shape[0]
    noise = W.interval()
    shortfall = np.zeros(n)
    local_shortfall = np.zeros(n)
    radius = 0.0
    for train, test in _split(groups, T):
        if train.size < p + 2 or test.size == 0:
            continue
        Pt, Yt, Zt = Phi[:, train], Y[:, train], Z[:, train]
        Mt = (Yt - W.center[:, None]) @ np.linalg.pinv(Pt)
        Et = Yt - Mt @ Pt
        if L is None:
            try:
                if lipschitz == "sound":
                    Lt = sound_lipschitz(Zt, Et, W, min_dist, rules, factor)[0]
                else:  # the paper form: L of f
                    Lt = _lipschitz(Zt, Yt, min_dist, _noise_halfwidth(W))
            except ValueError:
                continue  # too few distinct samples in the half: nothing to check with
        else:
            Lt = L
        slope = Lt if lipschitz == "sound" else Lt / 2.0
        rho, nn = cKDTree(Zt.T).query(Z[:, test].T, k=1)
        rho = np.asarray(rho, dtype=float)
        e = Y[:, test] - Mt @ Phi[:, test]
        slack = slope[:, None] * rho[None, :]
        # The one-step bound at the point z_j: e = r + w in [D_i - L rho, U_i + L rho] ⊕ W
        # with i its nearest sample; every step whose regressor box holds z_j bounds r
        # there by a hull that includes [D_i, U_i] (and by a radius >= rho).
        b_lo, b_hi = residual_bounds(Et, Zt, W, Lt if lipschitz == "sound" else None)
        w_lo, w_hi = noise.lo[:, None], noise.hi[:, None]
        lo = b_lo[:, nn] + w_lo - slack
        hi = b_hi[:, nn] + w_hi + slack
        short = np.maximum(np.maximum(lo - e, e - hi), 0.0).max(axis=1)
        local_shortfall = np.maximum(local_shortfall, short)
        # The global bound: the hull of the half's [D, U] over all its samples.
        lo = b_lo.min(axis=1)[:, None] + w_lo - slack
        hi = b_hi.max(axis=1)[:, None] + w_hi + slack
        short = np.maximum(np.maximum(lo - e, e - hi), 0.0).max(axis=1)
        shortfall = np.maximum(shortfall, short)
        radius = max(radius, float(rho.max()))
    return shortfall, radius, local_shortfall


def fit_regression(
    Phi: FloatArray,
    Y: FloatArray,
    Z: FloatArray,
    W: Zonotope,
    *,
    names: Sequence[str],
    lipschitz: str = "sound",
    L: Any = None,
    delta: Any = None,
    min_dist: float | None = None,
    groups: Any = None,
    X_inv: FloatArray | None = None,
    inv: Sequence[int] = (),
    lipschitz_factor: float = 1.0,
    sparse_data: str = "refuse",
) -> RegressionFit:
    """Return the regression ``Y ≈ M Phi`` with its tested assumptions and error bounds.

    Parameters
    ----------
    Phi : ndarray, shape (p, T)
        Feature values (the constant feature named ``"1"``).
    Y : ndarray, shape (n, T)
        Next states, increments on the invariant coordinates.
    Z : ndarray, shape (d, T)
        Regressor samples (for the Lipschitz and covering estimates).
    W : Zonotope
        Noise set; ``M = (Y - c_w 1^T) Phi^+``.
    names : sequence of str, length p
        Feature names for the error messages.
    lipschitz : {"sound", "paper"}
    L : array_like, shape (n,), optional
        User-supplied Lipschitz bounds.
    delta : float, optional
        User-supplied covering radius.
    min_dist : float, optional
        Passed to `lipschitz_constants`.
    groups : ndarray of int, shape (T,), optional
        Trajectory ids (the held-out split keeps trajectories whole).
    X_inv : ndarray, shape (k, T), optional
        The invariant coordinates of the predecessors (`check_translation_invariance`).
    inv : sequence of int
        Their indices (for the message).
    lipschitz_factor : float, default 1.0
        Multiplies the estimated L of the sound form (`sound_lipschitz`, in the fit and in
        its held-out halves): `FINITE_SAMPLE_FACTOR` for a residual that the noise hides.
    sparse_data : {"refuse", "allow"}, default "refuse"
        With ``L`` estimated, fewer than `SAMPLES_PER_REGRESSOR` samples per regressor
        (``Z``'s rows) raise ValueError, or with ``"allow"`` warn (`check_density`,
        after the structural checks: too few samples per coefficient, excitation and
        translation invariance are reported first).

    Returns
    -------
    RegressionFit
        With the residual bounds of `residual_bounds` (``L`` of the sound form; the
        sample's own interval in the paper form) and the held-out margins.

    Raises
    ------
    ValueError
        An assumption the data contradict or cannot support (module docstring).
    """
    n, T = Y.shape
    p = Phi.shape[0]
    check_samples(T, p, "features " + ", ".join(names))
    check_excitation(Phi, names)
    if X_inv is not None:
        check_translation_invariance(Phi, Y, X_inv, W, inv)
    if L is None:
        # stacklevel 4: the warning points at the user's fit call (check_density <-
        # fit_regression <- FitSettings._regression <- the model's fit).
        check_density(T, Z.shape[0], sparse_data, stacklevel=4)
    M = (Y - W.center[:, None]) @ np.linalg.pinv(Phi)
    E = Y - M @ Phi
    delta_v = float(covering_radius(Z)) if delta is None else as_nonnegative_float(delta, "delta")
    if L is not None:
        L_v = as_vector(L, "L", n)
        if np.any(L_v < 0):
            raise ValueError("L must be >= 0")
        L_user: FloatArray | None = L_v
        rules = ("user",) * n
    elif lipschitz == "sound":
        L_v, rules = sound_lipschitz(Z, E, W, min_dist, factor=lipschitz_factor)
        L_user = None
    else:  # the paper form: L of f
        L_v = _lipschitz(Z, Y, min_dist, _noise_halfwidth(W))
        L_user, rules = None, ("chord",) * n
    short, radius, local_short = held_out_check(
        Phi,
        Y,
        Z,
        W,
        lipschitz=lipschitz,
        L=L_user,
        min_dist=min_dist,
        groups=groups,
        rules=rules,  # (used by the halves only in the sound form with L estimated)
        factor=lipschitz_factor,
    )
    b_lo, b_hi = residual_bounds(E, Z, W, L_v if lipschitz == "sound" else None)
    return RegressionFit(
        M=readonly(M),
        residual_lo=readonly(E.min(axis=1)),
        residual_hi=readonly(E.max(axis=1)),
        L=readonly(np.asarray(L_v, dtype=float)),
        delta=delta_v,
        margin=readonly(HELD_OUT_FACTOR * short),
        local_margin=readonly(HELD_OUT_FACTOR * local_short),
        radius=max(delta_v, radius),
        sample_lo=readonly(b_lo),
        sample_hi=readonly(b_hi),
        rules=rules,
    )
