"""Formation shape families: node counts, spacing, centring, and their lattices."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.distance import cdist, pdist

from formflight.errors import FormflightError
from formflight.planning import shapes

SPACING = 1.5


def _nearest(points: np.ndarray) -> np.ndarray:
    d = cdist(points, points)
    np.fill_diagonal(d, np.inf)
    return d.min(axis=1)


@pytest.mark.parametrize("shape", sorted(shapes.SHAPES))
@pytest.mark.parametrize("count", [1, 2, 5, 7, 9, 12, 22, 27, 37, 40, 50])
def test_count_distinct_centred(shape: str, count: int) -> None:
    p = shapes.SHAPES[shape](count, SPACING)
    assert p.shape == (count, 3)
    assert np.allclose(p.mean(axis=0), 0.0, atol=1e-12)
    if count > 1:
        # Least pairwise distance is the spacing: no two nodes closer, no shape shrunk.
        assert pdist(p).min() == pytest.approx(SPACING, rel=1e-9)


@pytest.mark.parametrize("shape", ["grid", "hex", "cube", "ring"])
@pytest.mark.parametrize("count", [4, 9, 20, 25, 27, 37])
def test_every_lattice_node_has_a_neighbour_at_the_spacing(shape: str, count: int) -> None:
    assert _nearest(shapes.SHAPES[shape](count, SPACING)) == pytest.approx(SPACING, rel=1e-9)


def test_square_counts_make_full_grids_and_cubes() -> None:
    for side in (3, 5):
        g = shapes.grid(side * side, SPACING)
        for axis in (0, 1):
            values = np.unique(np.round(g[:, axis], 9))
            assert values.size == side
            assert np.diff(values) == pytest.approx(SPACING)
        assert np.all(g[:, 2] == 0.0)
    c = shapes.cube(27, SPACING)
    for axis in range(3):
        assert np.unique(np.round(c[:, axis], 9)).size == 3


def test_ring_is_a_circle_with_chord_spacing() -> None:
    n = 12
    p = shapes.ring(n, SPACING)
    radius = np.linalg.norm(p[:, :2], axis=1)
    assert radius == pytest.approx(SPACING / (2 * math.sin(math.pi / n)))
    assert np.linalg.norm(np.diff(p, axis=0, append=p[:1]), axis=1) == pytest.approx(SPACING)


def test_hex_37_is_a_whole_hexagon_of_three_rings() -> None:
    p = shapes.hex_lattice(37, SPACING)
    r = np.linalg.norm(p, axis=1) / SPACING
    # Centre, then rings of 6, 12 and 18 nodes; the farthest are the corners at 3 spacings.
    assert r.max() == pytest.approx(3.0)
    assert np.sum(np.isclose(r, 0.0, atol=1e-9)) == 1
    # Six neighbours for every interior node of a triangular lattice.
    d = cdist(p, p) / SPACING
    assert np.sum(np.isclose(d[np.argmin(r)], 1.0)) == 6


def test_shell_lies_on_a_sphere() -> None:
    p = shapes.shell(50, SPACING)
    # Sphere fit, linear in (centre, R^2 - |centre|^2): |p|^2 = 2 p.c + (R^2 - |c|^2).
    a = np.column_stack([2 * p, np.ones(len(p))])
    sol, *_ = np.linalg.lstsq(a, np.sum(p**2, axis=1), rcond=None)
    radius = np.linalg.norm(p - sol[:3], axis=1)
    assert radius == pytest.approx(radius[0], rel=1e-9)
    assert _nearest(p).max() < 1.15 * SPACING


def test_formation_centres_on_the_given_point() -> None:
    centre = np.array([1.0, -2.0, 6.0])
    p = shapes.formation("cube", 22, SPACING, centre)
    assert p.mean(axis=0) == pytest.approx(centre)


def test_bad_arguments() -> None:
    with pytest.raises(FormflightError, match="unknown shape"):
        shapes.formation("star", 5, SPACING, np.zeros(3))
    with pytest.raises(FormflightError, match="at least one"):
        shapes.grid(0, SPACING)
    with pytest.raises(FormflightError, match="spacing"):
        shapes.ring(5, 0.0)


@pytest.mark.parametrize("count", [2, 3, 7, 50, 199, 500, 2000])
def test_shell_least_distance_is_pdists_bit_for_bit(count: int) -> None:
    # The KD-tree search must give the radius the full distance matrix gave, to the bit,
    # so the reconfiguration benchmark's shells stay the same.
    k = np.arange(count) + 0.5
    z = 1.0 - 2.0 * k / count
    r = np.sqrt(1.0 - z**2)
    angle = math.pi * (3.0 - math.sqrt(5.0)) * k
    unit = np.column_stack([r * np.cos(angle), r * np.sin(angle), z])
    assert shapes._least_distance(unit) == pdist(unit).min()
    before = unit * (SPACING / pdist(unit).min())
    assert np.array_equal(shapes.shell(count, SPACING), before - before.mean(axis=0))
