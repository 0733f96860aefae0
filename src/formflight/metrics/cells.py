"""Near pairs of thousands of points, sample after sample: a neighbour list on cells, compiled.

A sample's pairs closer than a radius R are found with a cell list: the points
are put into cubic cells of side R (a key per cell, the points sorted by key),
and each point is compared only with the points of its own and the 26
neighbouring cells (13 of them, each pair once). The pairs found are kept with
the positions they were found at (a Verlet neighbour list), and the samples
that follow compare only those pairs: a pair not on the list was at least R
apart, so it is still at least ``R - (d1 + d2)`` apart, d1 and d2 the two
largest distances any point has moved since. While that reach is at least the
contact distance, and the least distance on the list is below it, the list's
close pairs and least distance are the sample's; else the list is built
again. The drones of a show move centimetres between samples: one build
serves tens of samples, and a sample costs a pass over the list.

Distances are ``sqrt((dx^2 + dy^2) + dz^2)``, the order of ``numpy.linalg.norm``
over the last axis, so they equal the brute-force ones exactly. Non-finite
points take part in no pair.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba as nb
import numpy as np

# Forward neighbour offsets: with the cell itself, every pair of adjacent cells once.
_OFFSETS = np.array(
    [
        (dx, dy, dz)
        for dx in (-1, 0, 1)
        for dy in (-1, 0, 1)
        for dz in (-1, 0, 1)
        if (dx, dy, dz) > (0, 0, 0)
    ],
    dtype=np.int64,
)
# Cells along one axis beyond which the keys could overflow int64: h is raised.
_MAX_CELLS_PER_AXIS = 1 << 20
# A dense table of cell starts while it has at most this many cells per point
# (and at least this many cells allowed): else the sorted keys are searched.
_DENSE_PER_POINT = 64
_DENSE_MIN = 1 << 20
# The list's radius beyond the distance it must answer for, relative (ours: on the light
# show of studies.flight_scale at 100 Hz, 0.25 lists about 0.7 pairs per drone and builds
# the list 4 times in the first 3 s, a 1 m step; a pass over it is a tenth of a build).
_SKIN = 0.25
# A list wider than this many times the radius the least distance needs is built again.
_WIDEST = 1.5
# Relative slack on the reach for the rounding of computed distances (a few 1e-16).
_ROUNDING = 1e-9


class PairMemory(NamedTuple):
    """What ``scan_samples`` carries from one chunk of samples to the next.

    Attributes
    ----------
    previous : ndarray (K,) int64
        Sorted keys ``i * N + j`` (i < j) of the pairs closer than the distance
        at the last sample.
    guess : float
        The last finite least distance [m], near the next one.
    radius : float
        The neighbour list's radius [m]; 0 while there is no list.
    reference : ndarray (N, 3)
        Where the points were when the list was built [m]; NaN rows for the
        non-finite ones.
    first, second : ndarray (L,) int64
        The pairs closer than ``radius`` then (first < second), by key.
    """

    previous: np.ndarray
    guess: float
    radius: float
    reference: np.ndarray
    first: np.ndarray
    second: np.ndarray


@nb.njit(cache=True)
def _finite(p, i):
    return math.isfinite(p[i, 0]) and math.isfinite(p[i, 1]) and math.isfinite(p[i, 2])


@nb.njit(cache=True)
def _cells(p, h):
    """The finite points in cells of side ``h`` (raised if the extent needs it).

    Returns the point indices in cell order, their cells' coordinates and keys,
    the grid's size per axis, the cell starts (dense table, or empty), and h.
    """
    n = p.shape[0]
    index = np.empty(n, dtype=np.int64)
    m = 0
    for i in range(n):
        if _finite(p, i):
            index[m] = i
            m += 1
    index = index[:m]
    lo = np.full(3, np.inf)
    hi = np.full(3, -np.inf)
    for a in range(m):
        for c in range(3):
            v = p[index[a], c]
            lo[c] = min(lo[c], v)
            hi[c] = max(hi[c], v)
    for c in range(3):
        if m > 0:
            h = max(h, (hi[c] - lo[c]) / _MAX_CELLS_PER_AXIS)
    dims = np.ones(3, dtype=np.int64)
    for c in range(3):
        if m > 0:
            dims[c] = int((hi[c] - lo[c]) / h) + 1
    coord = np.empty((m, 3), dtype=np.int64)
    keys = np.empty(m, dtype=np.int64)
    for a in range(m):
        for c in range(3):
            coord[a, c] = min(int((p[index[a], c] - lo[c]) / h), dims[c] - 1)
        keys[a] = (coord[a, 0] * dims[1] + coord[a, 1]) * dims[2] + coord[a, 2]
    total = dims[0] * dims[1] * dims[2]
    if total <= max(_DENSE_PER_POINT * m, _DENSE_MIN):
        # Counting sort into a dense table of cell starts.
        start = np.zeros(total + 1, dtype=np.int64)
        for a in range(m):
            start[keys[a] + 1] += 1
        for k in range(total):
            start[k + 1] += start[k]
        fill = start[:-1].copy()
        order = np.empty(m, dtype=np.int64)
        for a in range(m):
            order[fill[keys[a]]] = a
            fill[keys[a]] += 1
    else:
        start = np.empty(0, dtype=np.int64)
        order = np.argsort(keys, kind="mergesort")
    return index[order], coord[order], keys[order], dims, start, h


@nb.njit(cache=True)
def _distance(p, i, q, j):
    dx = p[i, 0] - q[j, 0]
    dy = p[i, 1] - q[j, 1]
    dz = p[i, 2] - q[j, 2]
    return math.sqrt((dx * dx + dy * dy) + dz * dz)


@nb.njit(cache=True)
def _scan(p, h, offsets, collect):
    """Least distance of the pairs in adjacent cells of side h; with ``collect``, the pairs
    closer than the h used too.

    Returns (least, h used, sorted keys ``i * N + j`` (i < j) of the pairs closer
    than h, or none). Every pair closer than the h used is seen.
    """
    index, coord, keys, dims, start, h = _cells(p, h)
    n = p.shape[0]
    m = index.size
    dense = start.size > 0
    best = np.inf
    out = np.empty(16 if collect else 0, dtype=np.int64)
    count = 0
    a0 = 0
    while a0 < m:
        a1 = a0
        while a1 < m and keys[a1] == keys[a0]:
            a1 += 1
        cx, cy, cz = coord[a0, 0], coord[a0, 1], coord[a0, 2]
        for o in range(-1, offsets.shape[0]):
            if o < 0:  # the cell itself
                b0, b1 = a0, a1
            else:
                nx, ny, nz = cx + offsets[o, 0], cy + offsets[o, 1], cz + offsets[o, 2]
                if nx < 0 or ny < 0 or nz < 0 or nx >= dims[0] or ny >= dims[1] or nz >= dims[2]:
                    continue
                key = (nx * dims[1] + ny) * dims[2] + nz
                if dense:
                    b0, b1 = start[key], start[key + 1]
                else:
                    b0 = np.searchsorted(keys, key)
                    b1 = b0
                    while b1 < m and keys[b1] == key:
                        b1 += 1
            for a in range(a0, a1):
                for b in range(a + 1 if o < 0 else b0, b1):
                    i, j = index[a], index[b]
                    d = _distance(p, i, p, j)
                    if d < best:
                        best = d
                    if collect and d < h:
                        if count == out.size:
                            out = np.concatenate((out, np.empty(count, dtype=np.int64)))
                        out[count] = min(i, j) * n + max(i, j)
                        count += 1
        a0 = a1
    return best, h, np.sort(out[:count])


@nb.njit(cache=True)
def _moved(p, reference):
    """The two largest distances a point moved since ``reference`` [m]; inf if a point
    became finite or non-finite (or moved beyond the floats)."""
    first = 0.0
    second = 0.0
    for i in range(p.shape[0]):
        dx = p[i, 0] - reference[i, 0]
        dy = p[i, 1] - reference[i, 1]
        dz = p[i, 2] - reference[i, 2]
        squared = (dx * dx + dy * dy) + dz * dz
        if squared <= second:
            continue
        if squared < np.inf:
            if squared > first:
                second = first
                first = squared
            else:
                second = squared
        elif math.isfinite(reference[i, 0]) or _finite(p, i):
            return np.inf, np.inf
    return math.sqrt(first), math.sqrt(second)


@nb.njit(cache=True)
def _on_list(p, first, second, limit):
    """Least distance of the listed pairs, and the keys of those closer than ``limit``
    (sorted, as the list is)."""
    n = p.shape[0]
    best = np.inf
    out = np.empty(0, dtype=np.int64)
    count = 0
    for a in range(first.size):
        i, j = first[a], second[a]
        d = _distance(p, i, p, j)
        if d < best:
            best = d
        if d < limit:
            if count == out.size:
                out = np.concatenate((out, np.empty(max(count, 16), dtype=np.int64)))
            out[count] = i * n + j
            count += 1
    return best, out[:count]


@nb.njit(cache=True)
def _onsets(current, previous):
    """How many of the sorted keys ``current`` are not in the sorted ``previous``."""
    count = 0
    j = 0
    for k in current:
        while j < previous.size and previous[j] < k:
            j += 1
        if j >= previous.size or previous[j] != k:
            count += 1
    return count


@nb.njit(cache=True)
def _scan_samples(points, limit, offsets, previous, guess, radius, reference, first, second):
    m, n = points.shape[0], points.shape[1]
    least = np.full(m, np.inf)
    onsets = 0
    for t in range(m):
        p = points[t]
        best = np.inf
        pairs = previous[:0]
        fresh = True
        # A list far wider than the least distance needs is built again, narrower.
        wanted = max(guess * 1.05, limit, 1e-9) * (1.0 + _SKIN)
        if 0.0 < radius <= _WIDEST * wanted:
            moved, moved_next = _moved(p, reference)
            reach = radius * (1.0 - _ROUNDING) - (moved + moved_next) * (1.0 + _ROUNDING)
            if reach >= limit:
                best, pairs = _on_list(p, first, second, limit)
                fresh = not best < reach
        if fresh:
            best, radius, keys = _scan(p, wanted, offsets, True)
            first = keys // n
            second = keys % n
            reference = np.full((n, 3), np.nan)
            for i in range(n):
                if _finite(p, i):
                    reference[i] = p[i]
            _, pairs = _on_list(p, first, second, limit)
            # The least is farther than the list reaches: larger cells until a pair is closer
            # than their side (any closer pair lies in adjacent cells).
            h = radius
            finite = 0
            for i in range(n):
                if _finite(p, i):
                    finite += 1
            while finite >= 2 and not best < h:
                h *= 2.0
                best, h, _ = _scan(p, h, offsets, False)
        least[t] = best
        if math.isfinite(best):
            guess = best
        onsets += _onsets(pairs, previous)
        previous = pairs
    return least, onsets, previous, guess, radius, reference, first, second


def _first_guess(p: np.ndarray) -> float:
    """A cell side near the least distance of ``p`` ``(N, 3)``: extent over N^(1/3)."""
    finite = p[np.isfinite(p).all(axis=1)]
    if finite.shape[0] < 2:
        return 1.0
    extent = float(np.max(finite.max(axis=0) - finite.min(axis=0)))
    return max(extent / finite.shape[0] ** (1.0 / 3.0), 1e-9)


def scan_samples(
    points: np.ndarray, distance: float, memory: PairMemory | None = None
) -> tuple[np.ndarray, int, PairMemory]:
    """Least distance per sample and contact onsets of samples ``points`` ``(M, N, 3)`` [m].

    An onset is a pair closer than ``distance`` that was not at the sample
    before (``memory.previous``; no pair before the first sample).

    Parameters
    ----------
    points : ndarray (M, N, 3)
        Positions at M consecutive samples [m].
    distance : float
        Contact distance [m].
    memory : PairMemory, optional
        What the call on the samples before returned; None at the first sample.

    Returns
    -------
    least : ndarray (M,)
        Least distance per sample [m]; inf with fewer than two finite points.
    onsets : int
        Contact onsets in these samples.
    memory : PairMemory
        To pass on with the next samples.
    """
    p = np.ascontiguousarray(points, dtype=np.float64)
    n = p.shape[1]
    if memory is None or memory.reference.shape[0] != n:
        guess = _first_guess(p[0]) if p.shape[0] else 1.0
        none = np.empty(0, dtype=np.int64)
        memory = PairMemory(none, guess, 0.0, np.full((n, 3), np.nan), none, none)
    limit = float(distance) if distance > 0.0 else 0.0
    least, onsets, *rest = _scan_samples(p, limit, _OFFSETS, *memory)
    return least, int(onsets), PairMemory(*rest)


def min_distance(points: np.ndarray, guess: float | None = None) -> float:
    """Least distance between two of ``points`` ``(N, 3)`` [m]; inf for fewer than two finite.

    ``guess`` [m], a distance near the answer (the previous sample's), sets the
    first cell size; the cells grow until a pair closer than their side is
    found, which is then the least (any closer pair lies in adjacent cells).
    """
    p = np.asarray(points, dtype=np.float64)[None]
    memory = None
    if guess is not None and np.isfinite(guess) and guess > 0.0:
        none = np.empty(0, dtype=np.int64)
        memory = PairMemory(none, float(guess), 0.0, np.full((p.shape[1], 3), np.nan), none, none)
    least, _, _ = scan_samples(p, 0.0, memory)
    return float(least[0])


def close_pairs(points: np.ndarray, distance: float) -> np.ndarray:
    """Sorted keys ``i * N + j`` (i < j) of the pairs of ``points`` closer than ``distance``."""
    _, _, memory = scan_samples(np.asarray(points)[None], distance)
    return memory.previous
