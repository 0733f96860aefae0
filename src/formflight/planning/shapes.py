"""Formation shapes: a family of slot sets, regenerated for any number of drones.

Publication V reconfigures six leaderless swarms after several drones fail;
the new formation is the same shape with fewer nodes. Neither the thesis nor
what is known of the publication gives the shapes, so these families and
their rules are ours (``docs/reconfiguration.md``). Every generator takes the
number of nodes ``count`` and the neighbour ``spacing`` [m] and returns slots
``(count, 3)`` centred on the origin (mean zero); :func:`formation` moves them
to a centre.

``line``
    A row abreast along the world y axis, ``spacing`` apart.
``v``
    A wedge: the apex node first, then nodes alternately on the left and the
    right arm, each arm trailing back (towards -x) at 45 degrees from the x
    axis, ``spacing`` apart along the arm.
``grid``
    Square lattice in the horizontal plane, ``ceil(sqrt(count))`` columns,
    filled row by row (the last row may be partial).
``ring``
    ``count`` nodes evenly on a horizontal circle whose chord between
    neighbours is ``spacing``.
``hex``
    The ``count`` nodes of a horizontal triangular (hexagonal) lattice nearest
    to a lattice node, ties broken by angle: 7, 19, 37 fill whole hexagons.
``cube``
    Cubic lattice, ``ceil(cbrt(count))`` nodes a side, filled row by row and
    layer by layer from the bottom.
``shell``
    A Fibonacci lattice (golden-angle spiral) on a sphere whose radius puts
    the closest pair exactly ``spacing`` apart; other neighbours are up to
    about 10 % farther.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from scipy.spatial import cKDTree
from scipy.spatial.distance import pdist

from formflight.errors import FormflightError

Shape = Callable[[int, float], np.ndarray]


def _centred(points: np.ndarray) -> np.ndarray:
    p = np.asarray(points, dtype=float)
    return p - p.mean(axis=0)


def _check(count: int, spacing: float) -> None:
    if count < 1:
        raise FormflightError(f"a formation needs at least one node, got {count}")
    if not spacing > 0:
        raise FormflightError(f"spacing must be positive, got {spacing}")


def line(count: int, spacing: float) -> np.ndarray:
    """A row along the y axis, ``spacing`` apart; ``(count, 3)`` [m], mean zero."""
    _check(count, spacing)
    k = np.arange(count)
    return _centred(np.column_stack([np.zeros(count), k * spacing, np.zeros(count)]))


# Half-angle of the wedge's arms from its axis (ours).
V_HALF_ANGLE = math.pi / 4


def v(count: int, spacing: float) -> np.ndarray:
    """A wedge, apex first, arms trailing towards -x; ``(count, 3)`` [m], mean zero."""
    _check(count, spacing)
    k = np.arange(count)
    along = (k + 1) // 2  # how far back on its arm: apex 0, then 1, 1, 2, 2, ...
    side = np.where(k % 2 == 1, 1.0, -1.0)  # odd nodes on the left (+y) arm
    x = -along * spacing * math.cos(V_HALF_ANGLE)
    y = side * along * spacing * math.sin(V_HALF_ANGLE)
    return _centred(np.column_stack([x, y, np.zeros(count)]))


def grid(count: int, spacing: float) -> np.ndarray:
    """Square lattice in the plane z = 0, row by row; ``(count, 3)`` [m], mean zero."""
    _check(count, spacing)
    cols = math.ceil(math.sqrt(count))
    k = np.arange(count)
    return _centred(np.column_stack([k % cols, k // cols, np.zeros(count)]) * spacing)


def ring(count: int, spacing: float) -> np.ndarray:
    """Evenly spaced on a circle, neighbour chord ``spacing``; ``(count, 3)`` [m], mean zero."""
    _check(count, spacing)
    if count == 1:
        return np.zeros((1, 3))
    radius = spacing / (2.0 * math.sin(math.pi / count))
    angle = 2.0 * math.pi * np.arange(count) / count
    return _centred(np.column_stack([np.cos(angle), np.sin(angle), np.zeros(count)]) * radius)


def hex_lattice(count: int, spacing: float) -> np.ndarray:
    """Triangular lattice nodes nearest to the centre, in z = 0; ``(count, 3)`` [m], mean zero."""
    _check(count, spacing)
    reach = math.ceil(math.sqrt(count)) + 1
    i, j = np.meshgrid(np.arange(-reach, reach + 1), np.arange(-reach, reach + 1))
    x = (i + 0.5 * j).ravel()
    y = (j * math.sqrt(3.0) / 2.0).ravel()
    # Round the radius so that lattice ties stay ties, then break them by angle.
    order = np.lexsort((np.arctan2(y, x) % (2 * math.pi), np.round(np.hypot(x, y), 9)))[:count]
    return _centred(np.column_stack([x[order], y[order], np.zeros(count)]) * spacing)


def cube(count: int, spacing: float) -> np.ndarray:
    """Cubic lattice filled row, column, layer; ``(count, 3)`` [m], mean zero."""
    _check(count, spacing)
    side = round(count ** (1.0 / 3.0))
    side += side**3 < count
    k = np.arange(count)
    return _centred(np.column_stack([k % side, (k // side) % side, k // side**2]) * spacing)


def shell(count: int, spacing: float) -> np.ndarray:
    """Fibonacci lattice on a sphere, least neighbour distance ``spacing``; ``(count, 3)`` [m]."""
    _check(count, spacing)
    if count == 1:
        return np.zeros((1, 3))
    k = np.arange(count) + 0.5
    z = 1.0 - 2.0 * k / count
    r = np.sqrt(1.0 - z**2)
    angle = math.pi * (3.0 - math.sqrt(5.0)) * k
    unit = np.column_stack([r * np.cos(angle), r * np.sin(angle), z])
    # The radius that makes the closest pair exactly `spacing` apart.
    return _centred(unit * (spacing / _least_distance(unit)))


def _least_distance(points: np.ndarray) -> float:
    """The least pairwise distance, equal to ``pdist(points).min()`` bit for bit.

    A KD-tree finds the near pairs, so 10,000 points need no 50-million-entry
    distance matrix; ``pdist`` then measures those candidates as it would have.
    """
    tree = cKDTree(points)
    near = tree.query(points, k=2)[0][:, 1].min()
    pairs = tree.query_pairs(near * (1.0 + 1e-9), output_type="ndarray")
    return float(min(pdist(points[pair]).min() for pair in pairs))


SHAPES: dict[str, Shape] = {
    "line": line,
    "v": v,
    "grid": grid,
    "ring": ring,
    "hex": hex_lattice,
    "cube": cube,
    "shell": shell,
}


def formation(shape: str, count: int, spacing: float, centre: np.ndarray) -> np.ndarray:
    """Slots of a shape family for ``count`` nodes, centred on ``centre`` (3,) [m].

    Returns
    -------
    ndarray (count, 3)
        Slot positions [m; world]; their mean is ``centre``.
    """
    if shape not in SHAPES:
        raise FormflightError(f"unknown shape {shape!r}; one of {', '.join(SHAPES)}")
    return SHAPES[shape](count, spacing) + np.asarray(centre, dtype=float)
