"""Thin plate spline (TPS) point matching, eq. (39): the ``"tps"`` assignment method.

Symbols as in the thesis, eq. (39): ``v_i`` are the drones' positions (the
model, initial formation), ``x_j`` the slots (the scene, desired formation),
``f`` the warp and ``lam`` its regularisation weight :math:`\\lambda`.

Choices that are ours, not the thesis's:

* TPS kernel :math:`U(r) = r^2 \\log r` in 2D and :math:`U(r) = -r` in 3D. The
  sign in 3D makes the kernel conditionally positive definite, so that
  ``lam > 0`` penalises bending as in eq. (39); at ``lam = 0`` the sign is
  irrelevant. ``lam`` multiplies :math:`w^T K w` (Chui & Rangarajan's
  convention), which equals the integral of eq. (39) up to a constant factor.
* No ridge is added: at ``lam = 0`` the interpolation system is solved as it
  stands, and degenerate control points (repeated, or all on one line in 2D /
  one plane in 3D) are rejected with an error instead.
* In :func:`match_tps` all coordinates are first divided by one length scale
  (the RMS distance of the slots from their centroid), so ``lam`` and the
  temperatures are dimensionless. The regularisation is annealed,
  ``lam_k = lam + lam_init * T_k / T_0``, so that the warp is nearly affine at
  high temperature, as in TPS-RPM; it ends at ``lam``.
* Soft correspondences: an entropic plan with marginals each drone 1, each
  slot 1, and one outlier row of mass ``m - n`` at zero cost collecting the
  slots left empty (drones have no outlier column: every surviving drone must
  get a slot), by Sinkhorn on a sparse, truncated kernel
  (:mod:`formflight.planning.sinkhorn`): per warp update one exact log-domain
  column update, then at most 3 scaling sweeps (a fixed small number, as in
  TPS-RPM), the potentials carried from step to step as warm starts. Kernel
  entries below ``exp(-12)`` of their column's largest are dropped, so at low
  temperature only near neighbours are kept.
* Annealing schedule: ``T_0`` 0.3 times the slots' largest variance (below
  twice that, all soft targets collapse onto the centroid; starting at 0.2-0.5
  of it matched rotated, bent grids as well as at 1 or better, at 0.1 not), two
  warp/correspondence alternations per temperature, cooling by 0.9 down to
  ``1e-2 T_0``, then by 0.6 (the correspondences are local by then: on
  rotated, bent grids the faster tail changed no assignment, while cooling
  faster above it did), down to ``T_final = max((0.05 * smallest slot
  spacing)**2, 1e-4 * T_0)``.
* The warp is a TPS on at most 150 centres (:class:`TpsBasis`): all drones
  when n <= 150, which is exactly :func:`fit_tps`; otherwise a farthest-point
  sample of the drones (:func:`farthest_point_centres`), the spline fitted by
  least squares to all n targets with the same bending penalty ``lam * w^T K
  w`` (the reduced-centre TPS of Donato & Belongie, ECCV 2002). At ``lam = 0``
  the reduced warp is then the least-squares spline on those centres, not an
  interpolant. Its factorisation is done once; each fit is two thin matrix
  products.
* Everything runs in a fixed order, so the result is deterministic.
* Drones flat in z (all z equal) are matched in 2D (x, y) by default, since a
  3D spline cannot be fitted to coplanar control points.
* The final assignment uses Euclidean (not squared) distances between the
  warped drones ``f(v_i)`` and the slots.
* Too few or degenerate drones for a warp: at most d + 1 of them in the
  matched dimensions d, or all on one line (2D) or plane (3D, not flat in z),
  or two at the same place. With at most d + 1 affinely independent drones
  the affine part of ``f`` alone carries them onto any d + 1 targets: the
  bending term is zero and the data term is zero for *every* assignment, so
  eq. (39) cannot choose. With degenerate drones the affine part off their
  line or plane is not determined by them and the fit is singular (and two
  drones at one point cannot be interpolated to two slots). In both cases
  nothing determines a deformation, so the warp is held at what the
  annealing starts from, the identity ``f(v) = v``: eq. (39) is then its
  data term alone, :math:`\\sum_i |x_{a(i)} - v_i|^2`, and that is what is
  minimised, exactly, by ``linear_sum_assignment`` on squared distances (the
  ``"capt"`` criterion), in every coordinate (z included even for drones
  flat in z: no spline is fitted, so nothing asks for it to be dropped;
  ``dims`` given to :func:`match_tps` restricts it). It is also where the
  annealing itself would end with ``f`` fixed: the entropic plan on the cost
  :math:`|x_j - v_i|^2` (outlier row at zero cost) tends, as T -> 0, to the
  least-squares transport. ``lam`` has no effect there (no bending freedom).
"""

from __future__ import annotations

from dataclasses import dataclass

import numba as nb
import numpy as np
from scipy.linalg import solve_triangular
from scipy.sparse import csr_matrix
from scipy.spatial import cKDTree
from scipy.spatial.distance import cdist, pdist

from formflight.errors import AssignmentError
from formflight.planning._sets import check_lam, check_sets, lsa, point_array, real_array
from formflight.planning.sinkhorn import barycentres, soft_correspondence

__all__ = [
    "TpsBasis",
    "TpsMatch",
    "TpsWarp",
    "apply_tps",
    "farthest_point_centres",
    "fit_tps",
    "fit_tps_reduced",
    "match_tps",
]


@dataclass(frozen=True)
class TpsWarp:
    """A fitted thin plate spline :math:`f(p) = \\sum_i w_i U(|p - c_i|) + a_0 + A p`.

    Attributes
    ----------
    centres : ndarray (k, d)
        Control points :math:`c_i`, in the units of the fit.
    weights : ndarray (k, d)
        Kernel weights :math:`w_i`.
    affine : ndarray (d + 1, d)
        Affine part; row 0 is the offset :math:`a_0`, rows 1.. are :math:`A^T`.
    """

    centres: np.ndarray
    weights: np.ndarray
    affine: np.ndarray

    def __call__(self, points: np.ndarray) -> np.ndarray:
        """Warp ``points`` (q, d); see :func:`apply_tps`."""
        return apply_tps(self, points)


@dataclass(frozen=True)
class TpsMatch:
    """Result of :func:`match_tps`.

    Attributes
    ----------
    assignment : ndarray (n,) of int
        Slot index of each drone, all distinct.
    warped : ndarray (n, d)
        Warped drone positions :math:`f(v_i)` [m], in the matched dimensions.
    correspondence : scipy.sparse.csr_matrix (n, m)
        Final soft correspondence matrix, truncated (see
        :mod:`formflight.planning.sinkhorn`); each row sums to 1.
    dims : int
        Dimensions used for the matching, 2 (x, y) or 3.
    """

    assignment: np.ndarray
    warped: np.ndarray
    correspondence: csr_matrix
    dims: int


def _kernel(r: np.ndarray, d: int) -> np.ndarray:
    if d == 2:
        safe = np.where(r > 0, r, 1.0)
        return np.where(r > 0, r**2 * np.log(safe), 0.0)
    return -r


def fit_tps(source: np.ndarray, target: np.ndarray, lam: float = 0.0) -> TpsWarp:
    """Fit the thin plate spline that minimises eq. (39).

    Solves

    .. math::
        \\begin{bmatrix} K + \\lambda I & P \\\\ P^T & 0 \\end{bmatrix}
        \\begin{bmatrix} w \\\\ a \\end{bmatrix}
        = \\begin{bmatrix} y \\\\ 0 \\end{bmatrix},
        \\quad K_{ij} = U(|c_i - c_j|),\\ P = [1, c]

    with :math:`U(r) = r^2 \\log r` in 2D and :math:`U(r) = -r` in 3D. At
    ``lam = 0`` the warp interpolates: ``f(source) == target``.

    Parameters
    ----------
    source : ndarray (k, d)
        Control points :math:`v_i`, d = 2 or 3 [m].
    target : ndarray (k, d)
        Their images :math:`x_i` [m].
    lam : float
        Regularisation :math:`\\lambda >= 0`, in the units of the kernel
        values (m^2 in 2D, m in 3D, for coordinates in m).

    Returns
    -------
    TpsWarp

    Raises
    ------
    AssignmentError
        On bad shapes, negative ``lam``, or control points that do not span
        the affine space (fewer than d + 1, all collinear in 2D or coplanar in
        3D), or repeated control points at ``lam = 0``.
    """
    c = point_array("source", source, (2, 3))
    y = real_array("target", target)
    if c.shape != y.shape or c.shape[0] == 0:
        raise AssignmentError(
            f"source and target must both be (k, 2) or (k, 3), k >= 1, got {c.shape} and {y.shape}"
        )
    lam = check_lam(lam)
    k, d = c.shape
    P = np.hstack([np.ones((k, 1)), c])
    if np.linalg.matrix_rank(P) < d + 1:
        raise AssignmentError(
            f"TPS control points must span {d}D (at least {d + 1} points, not all on one "
            f"{'line' if d == 2 else 'plane'}); for a flat formation match in 2D"
        )
    if lam == 0 and k > 1 and pdist(c).min() == 0:
        raise AssignmentError("repeated TPS control points cannot be interpolated at lam = 0")
    K = _kernel(cdist(c, c), d) + lam * np.eye(k)
    A = np.block([[K, P], [P.T, np.zeros((d + 1, d + 1))]])
    rhs = np.vstack([y, np.zeros((d + 1, d))])
    try:
        sol = np.linalg.solve(A, rhs)
    except np.linalg.LinAlgError:
        raise AssignmentError("TPS system is singular (repeated control points?)") from None
    return TpsWarp(centres=c, weights=sol[:k], affine=sol[k:])


def apply_tps(warp: TpsWarp, points: np.ndarray) -> np.ndarray:
    """Evaluate a fitted warp.

    Parameters
    ----------
    warp : TpsWarp
        From :func:`fit_tps`.
    points : ndarray (q, d)
        Points to warp, in the units of the fit [m].

    Returns
    -------
    ndarray (q, d)
        Warped points [m].
    """
    d = warp.centres.shape[1]
    q = point_array("points", points, (d,))
    U = _kernel(cdist(q, warp.centres), d)
    return U @ warp.weights + warp.affine[0] + q @ warp.affine[1:]


def farthest_point_centres(points: np.ndarray, k: int) -> np.ndarray:
    """Indices of ``k`` points chosen by farthest-point sampling (deterministic).

    Starts from the point nearest the centroid, then repeatedly adds the point
    farthest from those chosen; ties go to the lowest index.

    Parameters
    ----------
    points : ndarray (n, d)
        Points to choose from.
    k : int
        How many, 1 <= k <= n.

    Returns
    -------
    ndarray (k,) of int
    """
    pts = point_array("points", points)
    n = pts.shape[0]
    if not isinstance(k, int | np.integer) or not 1 <= k <= n:
        raise AssignmentError(f"need 1 <= k <= {n} centres, got {k}")
    chosen = np.empty(k, dtype=int)
    chosen[0] = int(np.argmin(np.sum((pts - pts.mean(axis=0)) ** 2, axis=1)))
    gap = np.sum((pts - pts[chosen[0]]) ** 2, axis=1)
    for i in range(1, k):
        chosen[i] = int(np.argmax(gap))
        gap = np.minimum(gap, np.sum((pts - pts[chosen[i]]) ** 2, axis=1))
    return chosen


@nb.njit(cache=True)
def _smooth(h: np.ndarray, y: np.ndarray, shrink: np.ndarray) -> np.ndarray:
    """:math:`H \\mathrm{diag}(shrink) H^T y` in plain compiled loops.

    Called about a hundred times per match with a thin H (n x k, k <= 150): BLAS
    threads gain nothing at this size, and on a busy machine they spin and double
    the CPU time.
    """
    n, k = h.shape
    d = y.shape[1]
    zt = np.zeros((d, k))
    for i in range(n):
        for e in range(d):
            yie = y[i, e]
            for c in range(k):
                zt[e, c] += h[i, c] * yie
    for e in range(d):
        for c in range(k):
            zt[e, c] *= shrink[c]
    out = np.empty((n, d))
    for i in range(n):
        for e in range(d):
            acc = 0.0
            for c in range(k):
                acc += h[i, c] * zt[e, c]
            out[i, e] = acc
    return out


@dataclass(frozen=True)
class TpsBasis:
    """Thin plate splines with fixed centres, fitted by least squares on fixed points.

    The reduced-centre TPS (Donato & Belongie, ECCV 2002, "simple subset"):
    among the splines :math:`f(p) = \\sum_{c} w_c U(|p - c|) + a_0 + A p` whose
    centres are a subset ``c`` of the control points ``v``, minimise eq. (39)'s
    energy in Chui & Rangarajan's form,

    .. math::
        \\sum_i |y_i - f(v_i)|^2 + \\lambda\\, w^T K_{cc} w,
        \\quad P_c^T w = 0,

    so :math:`\\lambda` weighs the same bending energy :math:`w^T K w` as in
    :func:`fit_tps`. With all control points as centres the minimiser is
    :func:`fit_tps`'s.

    Factored once for all targets and all :math:`\\lambda`: the side condition
    goes by :math:`w = Q_2 \\gamma` (:math:`Q_2` an orthonormal basis of the null
    space of :math:`P_c^T`); :math:`Q_2^T K_{cc} Q_2 = E^T E` (positive
    definite, the kernel being conditionally positive definite); the design
    matrix :math:`B = [U_{vc} Q_2, P_v] = Q_B R`; and the SVD :math:`[E, 0]
    R^{-1} = U \\Sigma V^T`. Then the coefficients are :math:`[\\gamma; a] =
    R^{-1} V D V^T Q_B^T y` and the fitted values :math:`f(v) = Q_B V D V^T
    Q_B^T y` with :math:`D = \\mathrm{diag}(1 / (1 + \\lambda \\sigma_i^2))`: two
    thin matrix products per fit, no factorisation.

    Build with :meth:`build`.

    Attributes
    ----------
    centres : ndarray (k, d)
        Spline centres.
    null : ndarray (k, k - d - 1)
        :math:`Q_2`.
    basis : ndarray (n, k)
        :math:`H = Q_B V`, orthonormal columns.
    coef_map : ndarray (k, k)
        :math:`R^{-1} V`.
    sigma2 : ndarray (k,)
        :math:`\\sigma_i^2`, zero past the rank of :math:`E`.
    """

    centres: np.ndarray
    null: np.ndarray
    basis: np.ndarray
    coef_map: np.ndarray
    sigma2: np.ndarray

    @classmethod
    def build(cls, source: np.ndarray, centres: np.ndarray) -> TpsBasis:
        """Factor the reduced TPS of control points ``source`` (n, d) with ``centres`` (k, d)."""
        v = real_array("source", source)
        c = real_array("centres", centres)
        if v.ndim != 2 or c.ndim != 2 or v.shape[1] != c.shape[1] or v.shape[1] not in (2, 3):
            raise AssignmentError(
                f"source and centres must be (n, d) and (k, d), d = 2 or 3; "
                f"got {v.shape} and {c.shape}"
            )
        k, d = c.shape
        if k > v.shape[0]:
            raise AssignmentError(f"more centres ({k}) than control points ({v.shape[0]})")
        P_c = np.hstack([np.ones((k, 1)), c])
        if np.linalg.matrix_rank(P_c) < d + 1:
            raise AssignmentError(
                f"TPS control points must span {d}D (at least {d + 1} points, not all on one "
                f"{'line' if d == 2 else 'plane'}); for a flat formation match in 2D"
            )
        if k > 1 and cKDTree(c).query(c, k=2)[0][:, 1].min() == 0:
            raise AssignmentError("repeated TPS centres")
        try:
            return cls._factor(v, c)
        except np.linalg.LinAlgError as exc:
            raise AssignmentError(f"TPS factorisation failed: {exc}") from None

    @classmethod
    def _factor(cls, v: np.ndarray, c: np.ndarray) -> TpsBasis:
        k, d = c.shape
        P_c = np.hstack([np.ones((k, 1)), c])
        null = np.linalg.qr(P_c, mode="complete")[0][:, d + 1 :]
        s = null.T @ _kernel(cdist(c, c), d) @ null
        evals, evecs = np.linalg.eigh((s + s.T) / 2)
        bend = np.sqrt(np.clip(evals, 0.0, None))[:, None] * evecs.T
        design = np.hstack([_kernel(cdist(v, c), d) @ null, np.ones((len(v), 1)), v])
        q_b, r_b = np.linalg.qr(design)
        diag = np.abs(np.diag(r_b))
        if diag.min() <= 1e-12 * diag.max():
            raise AssignmentError(
                "TPS least-squares fit is singular (repeated or degenerate control points)"
            )
        g = solve_triangular(r_b, np.hstack([bend, np.zeros((k - d - 1, d + 1))]).T, trans="T").T
        _, sigma, vt = np.linalg.svd(g, full_matrices=True)
        sigma2 = np.zeros(k)
        sigma2[: sigma.size] = sigma**2
        return cls(
            centres=c,
            null=null,
            basis=q_b @ vt.T,
            coef_map=solve_triangular(r_b, vt.T),
            sigma2=sigma2,
        )

    def _spectrum(self, target: np.ndarray, lam: float) -> np.ndarray:
        lam = check_lam(lam)
        z = self.basis.T @ np.asarray(target, dtype=float)
        return z / (1.0 + lam * self.sigma2)[:, None]

    def values(self, target: np.ndarray, lam: float) -> np.ndarray:
        """The fit to ``target`` (n, d) evaluated at the control points, (n, d)."""
        lam = check_lam(lam)
        y = np.ascontiguousarray(target, dtype=float)
        return np.asarray(_smooth(self.basis, y, 1.0 / (1.0 + lam * self.sigma2)))

    def fit(self, target: np.ndarray, lam: float) -> TpsWarp:
        """The fit to ``target`` (n, d) as a :class:`TpsWarp`, to evaluate anywhere."""
        coef = self.coef_map @ self._spectrum(target, lam)
        r = self.null.shape[1]
        return TpsWarp(centres=self.centres, weights=self.null @ coef[:r], affine=coef[r:])


def fit_tps_reduced(
    source: np.ndarray, target: np.ndarray, centres: np.ndarray, lam: float = 0.0
) -> TpsWarp:
    """Least-squares TPS fit with the given centres; see :class:`TpsBasis`.

    Parameters
    ----------
    source : ndarray (n, d)
        Control points :math:`v_i`, d = 2 or 3 [m].
    target : ndarray (n, d)
        Their images :math:`y_i` [m].
    centres : ndarray (k, d)
        Spline centres, d + 1 <= k <= n, usually a subset of ``source``.
    lam : float
        Regularisation :math:`\\lambda >= 0`, as in :func:`fit_tps`.

    Returns
    -------
    TpsWarp
    """
    return TpsBasis.build(source, centres).fit(target, lam)


def _without_warp(v: np.ndarray, max_centres: int) -> bool:
    """Whether drones ``v`` (n, d) leave a TPS no bending freedom or no unique fit.

    True for n <= d + 1 (the affine part alone matches any assignment), for
    drones that do not span d dimensions (collinear, coplanar in 3D) and,
    when every drone is a centre, for two drones at the same place.
    """
    n, d = v.shape
    if n <= d + 1 or np.linalg.matrix_rank(np.hstack([np.ones((n, 1)), v])) < d + 1:
        return True
    return n <= max_centres and cKDTree(v).query(v, k=2)[0][:, 1].min() == 0


def _identity_match(p: np.ndarray, s: np.ndarray) -> TpsMatch:
    """The match with the warp held at the identity: least sum of squared distances.

    Eq. (39) at :math:`f(v) = v` is :math:`\\sum_i |x_{a(i)} - v_i|^2`; see the
    module docstring for why this is the answer when no warp can be fitted.
    """
    n, m = p.shape[0], s.shape[0]
    result = lsa(cdist(p, s, "sqeuclidean"))
    corr = csr_matrix((np.ones(n), (np.arange(n), result)), shape=(n, m))
    return TpsMatch(assignment=result, warped=p.copy(), correspondence=corr, dims=p.shape[1])


# Below this fraction of the start temperature the correspondences are local and the
# global shape of the match is settled (measured on rotated, bent grids: cooling faster
# from here on changed no assignment), so the schedule speeds up.
_LOCAL_TEMPERATURE = 1e-2
_FAST_COOLING = 0.6
# Start temperature over the slots' largest variance. On the same grids, starting at
# 0.2-0.5 of it matched as well as or better than at 1 (it saves the ten or so most
# expensive, densest steps); at 0.1 the rotation was lost.
_START_FRACTION = 0.3


def _schedule(t0: float, t_final: float, cooling: float) -> np.ndarray:
    """Temperatures: ``t0 * cooling**k`` to ``_LOCAL_TEMPERATURE * t0``, then faster."""
    t_switch = max(_LOCAL_TEMPERATURE * t0, t_final)
    slow = t0 * cooling ** np.arange(int(np.ceil(np.log(t_switch / t0) / np.log(cooling))) + 1)
    fast_steps = int(np.ceil(np.log(t_final / slow[-1]) / np.log(_FAST_COOLING)))
    fast = slow[-1] * _FAST_COOLING ** np.arange(1, max(fast_steps, 0) + 1)
    return np.concatenate([slow, fast])


def match_tps(
    positions: np.ndarray,
    slots: np.ndarray,
    lam: float = 0.0,
    dims: int | None = None,
    lam_init: float = 1.0,
    max_centres: int = 150,
    cooling: float = 0.9,
) -> TpsMatch:
    """Match drones to slots with TPS-RPM-style annealing, then one drone per slot.

    Alternates soft correspondences :math:`M_{ij} \\propto
    \\exp(-|x_j - f(v_i)|^2 / T)` (Sinkhorn-normalised with an outlier row for
    the m - n empty slots, :func:`formflight.planning.sinkhorn.soft_correspondence`)
    with fitting :math:`f` to the targets :math:`\\sum_j M_{ij} x_j` (a TPS
    with at most ``max_centres`` centres, :class:`TpsBasis`, exactly
    :func:`fit_tps` when n <= ``max_centres``), lowering T by ``cooling``;
    finally assigns by ``linear_sum_assignment`` on the distances
    :math:`|f(v_i) - x_j|`. Schedule and approximations: module docstring.

    Parameters
    ----------
    positions : ndarray (n, 2) or (n, 3)
        Drone positions :math:`v_i` [m].
    slots : ndarray (m, 2) or (m, 3)
        Slot positions :math:`x_j` [m], m >= n.
    lam : float
        Final regularisation :math:`\\lambda` (dimensionless, after scaling by
        the slots' RMS radius).
    dims : {None, 2, 3}
        Dimensions to match in. None: 2 (x, y) when all drones' z are equal,
        else the array width.
    lam_init : float
        Extra regularisation at the starting temperature, annealed to 0.
    max_centres : int
        Most TPS centres; beyond it, centres are a farthest-point sample of the
        drones.
    cooling : float
        Temperature factor per step, in (0, 1).

    Returns
    -------
    TpsMatch

    Raises
    ------
    AssignmentError
        As :func:`formflight.planning.assignment.assign`, or on a bad ``dims``,
        ``cooling``, ``lam_init`` or ``max_centres``. Drones too few or too
        degenerate for a warp (at most ``dims + 1``, collinear, coplanar in 3D,
        coincident) are no error: the warp is held at the identity and the
        result is the least sum of squared distances, in ``dims`` dimensions if
        given, else in all the array's coordinates (module docstring).
    """
    p, s = check_sets(positions, slots)
    width = p.shape[1]
    if width not in (2, 3):
        raise AssignmentError(f"TPS matching needs 2D or 3D points, got width {width}")
    # Without a warp (below) nothing needs z dropped: the identity match uses every
    # coordinate unless dims was asked for.
    plain = width if dims is None else dims
    if dims is None:
        dims = 2 if width == 2 or np.ptp(p[:, 2]) == 0 else 3
    if dims not in (2, 3) or dims > width:
        raise AssignmentError(f"dims must be 2 or 3 (at most the width {width}), got {dims}")
    if not (isinstance(cooling, int | float | np.floating) and 0 < cooling < 1):
        raise AssignmentError(f"cooling must be in (0, 1), got {cooling}")
    lam = check_lam(lam)
    lam_init = check_lam(lam_init, "lam_init")
    if not isinstance(max_centres, int | np.integer) or max_centres < dims + 1:
        raise AssignmentError(f"max_centres must be an integer >= {dims + 1}, got {max_centres}")
    n, m = p.shape[0], s.shape[0]
    centre = s[:, :dims].mean(axis=0)
    scale = float(np.sqrt(np.mean(np.sum((s[:, :dims] - centre) ** 2, axis=1)))) or 1.0
    v = (p[:, :dims] - centre) / scale
    x = (s[:, :dims] - centre) / scale

    if _without_warp(v, max_centres):
        return _identity_match(p[:, :plain], s[:, :plain])
    pick = np.arange(n) if n <= max_centres else farthest_point_centres(v, max_centres)
    try:
        basis = TpsBasis.build(v, v[pick])
    except AssignmentError:
        # Nearly degenerate drones (the fit is numerically singular): no warp.
        return _identity_match(p[:, :plain], s[:, :plain])

    spacing = cKDTree(x).query(x, k=2)[0][:, 1] if m > 1 else np.ones(1)
    spacing = spacing[spacing > 0]
    # Above T = 2 * (largest slot variance) the soft targets collapse onto the centroid
    # and stay there, so annealing starts below that: at _START_FRACTION of the variance.
    spread = max(float(np.linalg.eigvalsh(np.cov(x.T, bias=True)).max()), 1e-2)
    t0 = _START_FRACTION * spread
    t_final = max((0.05 * (spacing.min() if spacing.size else 1.0)) ** 2, 1e-4 * t0)
    temps = _schedule(t0, t_final, cooling)

    potentials = None
    warped = v
    soft = None
    for t in temps:
        lam_t = lam + lam_init * t / t0
        for _ in range(2):
            soft = soft_correspondence(warped, x, float(t), potentials)
            potentials = soft.f
            warped = basis.values(barycentres(soft, x, n), lam_t)
    assert soft is not None
    drones = soft.plan[:n].tocsr()
    corr = csr_matrix(drones.multiply(1.0 / np.asarray(drones.sum(axis=1))))
    result = lsa(cdist(warped, x))
    return TpsMatch(
        assignment=result, warped=warped * scale + centre, correspondence=corr, dims=dims
    )
