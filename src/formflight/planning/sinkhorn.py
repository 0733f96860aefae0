"""Entropic soft correspondences with an outlier row, on a truncated kernel.

The soft-assign step of TPS-RPM (Chui & Rangarajan, CVPR 2000; thesis ref.
[34]): given points :math:`p_i` (the warped drones) and slots :math:`x_j`, the
plan

.. math::
    M_{ij} = \\exp\\big((f_i + g_j - |p_i - x_j|^2) / T\\big)

with row sums :math:`a_i = 1` (every drone gets one unit), column sums
:math:`b_j = 1` (every slot takes at most one), and, when there are more slots
than drones, one outlier row of cost 0 and mass ``m - n`` that takes the slots
left empty. The potentials ``f, g`` are kept in cost units (m^2 after scaling),
so they warm-start the next, lower temperature (epsilon scaling).

How it is computed (our choices, not the thesis's):

* One exact log-domain column update from the previous row potentials, in one
  compiled pass over all pairs; the kernel is stored sparse, keeping in each
  column only the entries within ``cutoff`` (natural-log units) of the
  column's largest, so the entries dropped weigh at most
  ``n * exp(-cutoff)`` of their column (1.4e-8 at n = 1,000 and the default
  25). At high temperature nearly every pair is kept; once the correspondences
  are local, only near neighbours are.
* Then Sinkhorn scaling sweeps (``u = a / K v``, ``v = b / K^T u``) on that
  sparse kernel, at most ``sweeps`` of them, stopping when the row sums are
  within ``tol`` (relative) of their marginals; scalings are absorbed into the
  potentials at the end, or earlier when they leave [1e-100, 1e100]
  (stabilised scaling, Schmitzer, SIAM J. Sci. Comput. 2019).
* A drone left without any kept entry (only when the potentials are far off)
  gets its single best slot, so every row can be scaled.

All loops run in a fixed order: the result is deterministic.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba as nb
import numpy as np
from scipy.sparse import csc_matrix
from scipy.spatial.distance import cdist

__all__ = ["SoftMatch", "barycentres", "soft_correspondence"]

# Scalings beyond exp(+-_DRIFT) are absorbed and the kernel rebuilt, so an entry dropped
# at build time (below exp(-cutoff) of its column's largest) stays below
# exp(-cutoff + 2 * _DRIFT) of it: the truncation follows the potentials.
_DRIFT = 1.0


@dataclass(frozen=True)
class SoftMatch:
    """Result of :func:`soft_correspondence`.

    Attributes
    ----------
    plan : scipy.sparse.csc_matrix (r, m)
        Transport plan :math:`M`; r = n, or n + 1 with the outlier row last.
    f : ndarray (r,)
        Row potentials, cost units.
    g : ndarray (m,)
        Column potentials, cost units.
    row_error : float
        Largest relative row-sum error :math:`\\max_i |\\sum_j M_{ij} - a_i| / a_i`;
        columns are exact.
    sweeps : int
        Scaling sweeps run.
    """

    plan: csc_matrix
    f: np.ndarray
    g: np.ndarray
    row_error: float
    sweeps: int


@nb.njit(cache=True)
def _grow(arr: np.ndarray, size: int) -> np.ndarray:
    out = np.empty(max(size, 2 * arr.size), dtype=arr.dtype)
    out[: arr.size] = arr
    return out


@nb.njit(cache=True)
def _column_pass(
    pt: np.ndarray,
    x: np.ndarray,
    f: np.ndarray,
    log_b: np.ndarray,
    t: float,
    cutoff: float,
    outlier: bool,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Exact log-domain column update and the truncated kernel, as CSC arrays."""
    d, n = pt.shape
    m = x.shape[0]
    rows = n + 1 if outlier else n
    inv_t = 1.0 / t
    g = np.empty(m)
    indptr = np.zeros(m + 1, dtype=np.int64)
    cap = min(rows * m, 64 * (rows + m))
    indices = np.empty(cap, dtype=np.int32)
    data = np.empty(cap)
    buf = np.empty(rows)
    nnz = 0
    for j in range(m):
        for i in range(n):
            buf[i] = f[i]
        for k in range(d):
            xk = x[j, k]
            for i in range(n):
                diff = pt[k, i] - xk
                buf[i] -= diff * diff
        top = -np.inf
        for i in range(n):
            buf[i] *= inv_t
            if buf[i] > top:
                top = float(buf[i])
        if outlier:
            buf[n] = f[n] * inv_t
            if buf[n] > top:
                top = float(buf[n])
        if nnz + rows > indices.size:
            indices = _grow(indices, nnz + rows)
            data = _grow(data, nnz + rows)
        start = nnz
        total = 0.0
        for i in range(rows):
            if buf[i] > top - cutoff:
                e = np.exp(buf[i] - top)
                total += e
                indices[nnz] = i
                data[nnz] = e
                nnz += 1
        g[j] = t * (log_b[j] - top - np.log(total))
        scale = np.exp(log_b[j]) / total
        for q in range(start, nnz):
            data[q] *= scale
        indptr[j + 1] = nnz
    return g, indptr, indices[:nnz].copy(), data[:nnz].copy()


@nb.njit(cache=True)
def _scale(
    indptr: np.ndarray,
    indices: np.ndarray,
    data: np.ndarray,
    a: np.ndarray,
    b: np.ndarray,
    sweeps: int,
    tol: float,
    drift: float,
) -> tuple[np.ndarray, np.ndarray, float, int, bool]:
    """Sinkhorn scaling on a CSC kernel whose columns already sum to ``b``."""
    rows, m = a.size, b.size
    lo, hi = np.exp(-drift), np.exp(drift)
    u = np.ones(rows)
    v = np.ones(m)
    rs = np.empty(rows)
    err = np.inf
    done = 0
    for _ in range(sweeps + 1):
        rs[:] = 0.0
        for j in range(m):
            for q in range(indptr[j], indptr[j + 1]):
                rs[indices[q]] += data[q] * v[j]
        err = 0.0
        for i in range(rows):
            err = max(err, abs(u[i] * rs[i] - a[i]) / a[i])
        if err < tol or done == sweeps:
            return u, v, err, done, True
        for i in range(rows):
            u[i] = a[i] / rs[i]
        ok = True
        for j in range(m):
            cs = 0.0
            for q in range(indptr[j], indptr[j + 1]):
                cs += data[q] * u[indices[q]]
            v[j] = b[j] / cs
            if not (lo < v[j] < hi):
                ok = False
        for i in range(rows):
            if not (lo < u[i] < hi):
                ok = False
        done += 1
        if not ok:
            return u, v, err, done, False
    return u, v, err, done, True


@nb.njit(cache=True)
def _apply_scaling(
    indptr: np.ndarray, indices: np.ndarray, data: np.ndarray, u: np.ndarray, v: np.ndarray
) -> np.ndarray:
    out = np.empty_like(data)
    for j in range(v.size):
        for q in range(indptr[j], indptr[j + 1]):
            out[q] = data[q] * u[indices[q]] * v[j]
    return out


@nb.njit(cache=True)
def _barycentres(
    indptr: np.ndarray, indices: np.ndarray, data: np.ndarray, x: np.ndarray, n: int
) -> np.ndarray:
    acc = np.zeros((n, x.shape[1]))
    mass = np.zeros(n)
    for j in range(x.shape[0]):
        for q in range(indptr[j], indptr[j + 1]):
            i = indices[q]
            if i < n:
                mass[i] += data[q]
                for k in range(x.shape[1]):
                    acc[i, k] += data[q] * x[j, k]
    for i in range(n):
        acc[i] /= mass[i]
    return acc


def barycentres(plan: csc_matrix, slots: np.ndarray, n: int) -> np.ndarray:
    """Soft targets :math:`\\sum_j M_{ij} x_j / \\sum_j M_{ij}` of the first ``n`` rows, (n, d)."""
    return np.asarray(
        _barycentres(
            plan.indptr.astype(np.int64, copy=False),
            plan.indices.astype(np.int32, copy=False),
            plan.data,
            np.ascontiguousarray(slots, dtype=float),
            n,
        )
    )


def soft_correspondence(
    points: np.ndarray,
    slots: np.ndarray,
    temperature: float,
    f: np.ndarray | None = None,
    sweeps: int = 3,
    tol: float = 1e-4,
    cutoff: float = 12.0,
) -> SoftMatch:
    """Entropic plan between points and slots, outlier row for the empty slots.

    Parameters
    ----------
    points : ndarray (n, d)
        Warped drone positions :math:`f(v_i)`.
    slots : ndarray (m, d)
        Slots :math:`x_j`, m >= n, same units.
    temperature : float
        :math:`T > 0`, in squared units of the coordinates.
    f : ndarray (r,) or None
        Row potentials to start from (cost units), r = n, or n + 1 when m > n;
        None starts from zero.
    sweeps : int
        Most scaling sweeps per call.
    tol : float
        Stop when every row sum is within ``tol`` (relative) of its marginal.
    cutoff : float
        Kernel entries more than ``cutoff`` below their column's largest (in
        log units) are dropped; ``np.inf`` keeps every pair.

    Returns
    -------
    SoftMatch
    """
    p = np.ascontiguousarray(points, dtype=float)
    x = np.ascontiguousarray(slots, dtype=float)
    n, m = p.shape[0], x.shape[0]
    outlier = m > n
    a = np.ones(n + 1 if outlier else n)
    if outlier:
        a[-1] = m - n
    b = np.ones(m)
    f = np.zeros(a.size) if f is None else np.array(f, dtype=float)
    log_b = np.log(b)
    total = 0
    while True:
        g, indptr, indices, data = _column_pass(
            np.ascontiguousarray(p.T), x, f, log_b, float(temperature), float(cutoff), outlier
        )
        empty = np.flatnonzero(np.bincount(indices, minlength=a.size) == 0)
        if empty.size:
            # Only its relative values matter to a row's scaling, so one entry is enough.
            drones = empty[empty < n]
            log_m = (
                f[drones, None] + g[None, :] - cdist(p[drones], x, "sqeuclidean")
            ) / temperature
            if outlier and empty[-1] == n:
                log_m = np.vstack([log_m, (f[n] + g[None, :]) / temperature])
            best = np.argmax(log_m, axis=1)
            value = np.exp(np.maximum(log_m[np.arange(empty.size), best], -700.0))
            extra = csc_matrix((value, (empty, best)), shape=(a.size, m))
            kernel = (csc_matrix((data, indices, indptr), shape=(a.size, m)) + extra).tocsc()
            kernel.sort_indices()
            indptr = kernel.indptr.astype(np.int64)
            indices = kernel.indices.astype(np.int32)
            data = kernel.data
        drift = _DRIFT if np.isfinite(cutoff) else 200.0
        u, v, err, done, stable = _scale(indptr, indices, data, a, b, sweeps - total, tol, drift)
        total += done
        f = f + temperature * np.log(u)
        if stable or total >= sweeps:
            break
        # Scalings left the safe range: absorb them and rebuild the kernel (log domain).
    plan = csc_matrix((_apply_scaling(indptr, indices, data, u, v), indices, indptr), (a.size, m))
    g = g + temperature * np.log(v)
    return SoftMatch(plan=plan, f=f, g=g, row_error=float(err), sweeps=total)
