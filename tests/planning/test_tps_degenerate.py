"""TPS matching with too few or degenerate drones for a warp: the identity-warp fallback.

With at most d + 1 drones, or drones on one line / plane / point, ``match_tps``
holds the warp at the identity and minimises eq. (39)'s data term, the sum of
squared distances. Every expectation here is a brute force over all one-to-one
assignments, or (for many collinear drones) the closed-form order-preserving
matching.
"""

from __future__ import annotations

import itertools
import json
import subprocess
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from formflight.cli.main import app
from formflight.errors import InputFileError
from formflight.io.problem import load_problem
from formflight.planning.assignment import (
    AssignmentError,
    assign,
    assignment_costs,
    capt_separation_ok,
)
from formflight.planning.sinkhorn import barycentres, soft_correspondence
from formflight.planning.tps import fit_tps, fit_tps_reduced, match_tps
from tests.processes import formflight


def _least_squares_by_enumeration(p: np.ndarray, s: np.ndarray) -> float:
    """Least sum of squared distances over every injective drone -> slot map."""
    n, m = p.shape[0], s.shape[0]
    sq = np.sum((p[:, None, :] - s[None, :, :]) ** 2, axis=2)
    return min(
        float(sq[np.arange(n), list(perm)].sum()) for perm in itertools.permutations(range(m), n)
    )


def _check_fallback(p: np.ndarray, s: np.ndarray) -> None:
    n, m = p.shape[0], s.shape[0]
    a = assign(p, s, "tps")
    assert a.shape == (n,) and len(set(a.tolist())) == n
    assert np.all((a >= 0) & (a < m))
    best = _least_squares_by_enumeration(p, s)
    got = float(np.sum((s[a] - p) ** 2))
    assert got == pytest.approx(best, rel=1e-12, abs=1e-12)


def _drones(kind: str, n: int, d: int, rng: np.random.Generator) -> np.ndarray:
    """n drones in d dimensions: "general", or on a "line", a tilted "plane", a "point"."""
    if kind == "general":
        return rng.uniform(-5.0, 5.0, (n, d))
    origin = rng.uniform(-5.0, 5.0, d)
    if kind == "point":
        return np.tile(origin, (n, 1))
    if kind == "line":
        return origin + rng.uniform(-3.0, 3.0, (n, 1)) * rng.normal(size=d)
    # A plane through origin spanned by two random directions (tilted, not flat in z).
    basis = rng.normal(size=(2, d))
    return origin + rng.uniform(-3.0, 3.0, (n, 2)) @ basis


# (kind, d, n): every n <= d + 1 in general position, and degenerate sets larger than that.
CASES = (
    [("general", d, n) for d in (2, 3) for n in range(1, d + 2)]
    + [("line", d, n) for d in (2, 3) for n in (2, 3, 4)]
    + [("point", d, n) for d in (2, 3) for n in (2, 3, 4)]
    + [("plane", 3, n) for n in (3, 4)]
)


@pytest.mark.parametrize("extra", [0, 2])
@pytest.mark.parametrize(("kind", "d", "n"), CASES)
def test_tps_without_a_warp_is_the_least_sum_of_squares(kind, d, n, extra):
    rng = np.random.default_rng(100 * d + 10 * n + extra + len(kind))
    for _ in range(3):
        p = _drones(kind, n, d, rng)
        s = rng.uniform(-5.0, 5.0, (n + extra, d))
        _check_fallback(p, s)


@pytest.mark.parametrize("n", [1, 2, 3])
def test_drones_flat_in_z_fall_back_in_all_three_coordinates(n):
    # Drones at one altitude, slots at several: the fallback fits no spline, so it keeps
    # z (a drone is not sent 100 m up for a slot that is nearer in x, y only).
    rng = np.random.default_rng(n)
    p = np.column_stack([rng.uniform(-3.0, 3.0, (n, 2)), np.full(n, 5.0)])
    s = np.column_stack([rng.uniform(-3.0, 3.0, (n + 2, 2)), rng.uniform(0.0, 100.0, n + 2)])
    _check_fallback(p, s)
    one = np.array([[0.0, 0.0, 0.0]])
    slots = np.array([[0.0, 0.0, 100.0], [1.0, 0.0, 0.0]])
    np.testing.assert_array_equal(assign(one, slots, "tps"), [1])


def test_flat_drones_with_dims_given_fall_back_in_those_dimensions():
    p = np.array([[0.0, 0.0, 0.0], [4.0, 0.0, 0.0]])
    s = np.array([[0.0, 0.0, 100.0], [1.0, 0.0, 0.0], [4.0, 0.0, 50.0]])
    result = match_tps(p, s, dims=2)
    assert result.dims == 2
    expected = _least_squares_by_enumeration(p[:, :2], s[:, :2])
    assert float(np.sum((s[result.assignment, :2] - p[:, :2]) ** 2)) == pytest.approx(expected)


def test_fallback_match_reports_the_identity_warp_and_a_hard_correspondence():
    rng = np.random.default_rng(5)
    p = rng.uniform(-2.0, 2.0, (2, 3))
    s = rng.uniform(-2.0, 2.0, (4, 3))
    result = match_tps(p, s, lam=3.0)
    np.testing.assert_array_equal(result.warped, p)
    corr = result.correspondence.toarray()
    np.testing.assert_array_equal(corr.sum(axis=1), np.ones(2))
    np.testing.assert_array_equal(np.argmax(corr, axis=1), result.assignment)
    # No bending freedom: lam changes nothing.
    np.testing.assert_array_equal(match_tps(p, s, lam=0.0).assignment, result.assignment)


@pytest.mark.parametrize("d", [2, 3])
def test_many_collinear_drones_onto_the_same_line_keep_their_order(d):
    # Squared distance is convex, so on one line the order-preserving matching is the
    # least sum of squares (closed form); 60 drones, far beyond a brute force.
    rng = np.random.default_rng(40 + d)
    origin, direction = rng.normal(size=d), rng.normal(size=d)
    t, u = rng.uniform(0.0, 50.0, 60), rng.uniform(0.0, 50.0, 60)
    p, s = origin + t[:, None] * direction, origin + u[:, None] * direction
    a = assign(p, s, "tps")
    expected = np.empty(60, dtype=int)
    expected[np.argsort(t)] = np.argsort(u)
    np.testing.assert_array_equal(a, expected)


def test_four_drones_losing_two_take_the_nearest_consistent_slots():
    # A square of four loses two adjacent drones; the two survivors and four slots.
    slots = np.array([[0.0, 0.0, 5.0], [2.0, 0.0, 5.0], [2.0, 2.0, 5.0], [0.0, 2.0, 5.0]])
    survivors = slots[[0, 1]] + [0.3, 0.2, 0.0]
    _check_fallback(survivors, slots)


@settings(derandomize=True, max_examples=60, deadline=None)
@given(
    kind=st.sampled_from(["general", "line", "point", "plane"]),
    d=st.sampled_from([2, 3]),
    n=st.integers(1, 4),
    extra=st.integers(0, 2),
    seed=st.integers(0, 2**32 - 1),
)
def test_property_fallback_is_one_to_one_and_optimal(kind, d, n, extra, seed):
    if kind == "general":
        n = min(n, d + 1)  # more would be a well-posed warp
    if kind == "plane" and d == 2:
        kind = "general" if n <= 3 else "line"
    rng = np.random.default_rng(seed)
    p = _drones(kind, n, d, rng)
    # Integer slots make ties common; the cost, not the permutation, is compared.
    s = rng.integers(-3, 4, (n + extra, d)).astype(float)
    _check_fallback(p, s)


# --- bad input: every error is an AssignmentError with a clear message -----------------

P3 = np.eye(3)


@pytest.mark.parametrize(
    ("positions", "slots", "kwargs", "words"),
    [
        ([[np.nan, 0.0, 0.0]], P3, {}, "finite"),
        ([[np.inf, 0.0, 0.0]], P3, {}, "finite"),
        ([["a", 0.0, 0.0]], P3, {}, "real numbers"),
        ([[0.0, 0.0], [1.0]], P3, {}, "real numbers"),
        (np.zeros((0, 3)), P3, {}, "at least one drone"),
        (np.zeros((1, 0)), np.zeros((1, 0)), {}, "d >= 1"),
        (np.zeros((1, 1)), np.zeros((1, 1)), {}, "2D or 3D"),
        (np.zeros((1, 4)), np.zeros((1, 4)), {}, "2D or 3D"),
        (np.zeros((1, 3)), np.zeros((1, 2)), {}, "arrays"),
        (np.zeros(3), P3, {}, "arrays"),
        ([[1e200, 0.0, 0.0]], P3, {}, "at most"),
        (P3, P3[:2], {}, "fewer slots than drones"),
        (P3, P3, {"lam": np.nan}, "lam"),
        (P3, P3, {"lam": -1.0}, "lam"),
        (P3, P3, {"lam": "big"}, "lam"),
    ],
)
def test_tps_bad_input_is_an_assignment_error(positions, slots, kwargs, words):
    with pytest.raises(AssignmentError, match=words):
        assign(positions, slots, "tps", **kwargs)


@pytest.mark.parametrize(
    ("kwargs", "words"),
    [
        ({"dims": 4}, "dims"),
        ({"cooling": np.nan}, "cooling"),
        ({"cooling": 1.0}, "cooling"),
        ({"lam_init": -1.0}, "lam_init"),
        ({"max_centres": 2}, "max_centres"),
    ],
)
def test_match_tps_bad_parameters_are_assignment_errors(kwargs, words):
    rng = np.random.default_rng(0)
    with pytest.raises(AssignmentError, match=words):
        match_tps(rng.uniform(size=(8, 3)), rng.uniform(size=(8, 3)), **kwargs)


@pytest.mark.parametrize(
    ("assignment", "words"),
    [
        ([0, 1, 5], "integers in"),
        ([0, 1, -1], "integers in"),
        ([0, 1, 1.5], "integers in"),
        ([0, 0, 1], "two drones"),
        ([0, 1], "shape"),
        ([0, 1, np.nan], "finite"),
    ],
)
def test_bad_assignments_are_assignment_errors(assignment, words):
    with pytest.raises(AssignmentError, match=words):
        assignment_costs(P3, P3, assignment)
    with pytest.raises(AssignmentError, match=words):
        capt_separation_ok(P3, P3, assignment, 0.1)


def test_fit_and_sinkhorn_bad_input_are_assignment_errors():
    with pytest.raises(AssignmentError, match="finite"):
        fit_tps([[np.nan, 0.0]] * 4, [[0.0, 0.0]] * 4)
    with pytest.raises(AssignmentError, match="k >= 1"):
        fit_tps(np.zeros((0, 2)), np.zeros((0, 2)))
    with pytest.raises(AssignmentError, match="radius"):
        capt_separation_ok(P3, P3, [0, 1, 2], np.nan)
    with pytest.raises(AssignmentError, match="finite"):
        soft_correspondence([[np.nan, 0.0]], [[0.0, 0.0]], 1.0)
    with pytest.raises(AssignmentError, match="temperature"):
        soft_correspondence([[0.0, 0.0]], [[0.0, 0.0]], 0.0)
    with pytest.raises(AssignmentError, match="1 <= n <= m"):
        soft_correspondence([[0.0, 0.0], [1.0, 1.0]], [[0.0, 0.0]], 1.0)
    with pytest.raises(AssignmentError, match="f:"):
        soft_correspondence([[0.0, 0.0]], [[0.0, 0.0]], 1.0, f=[1.0, 2.0, 3.0])
    soft = soft_correspondence([[0.0, 0.0]], [[0.0, 0.0]], 1.0)
    with pytest.raises(AssignmentError, match="slots"):
        barycentres(soft, [[0.0, 0.0, 0.0, 0.0]], 1)
    with pytest.raises(AssignmentError, match="n must be"):
        barycentres(soft, [[0.0, 0.0]], 5)


def test_coincident_drones_and_slots_are_no_error_for_tps():
    # Two drones at one point cannot be interpolated by a spline: the fallback takes them.
    p = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 1.0], [3.0, 1.0, 2.0], [1.0, 4.0, 0.0], [2, 2, 2]])
    s = np.random.default_rng(1).uniform(-3.0, 3.0, (6, 3))
    _check_fallback(p, s)
    same = np.zeros((4, 2))
    _check_fallback(same, same)


# --- the CLI: a four-drone problem that lost two ----------------------------------------


def _write(tmp_path: Path, data: dict) -> Path:
    path = tmp_path / "problem.json"
    path.write_text(json.dumps(data))
    return path


SQUARE = {
    "positions": [[0.1, 0.0], [2.0, 0.2], [2.1, 2.0], [0.0, 1.9]],
    "slots": [[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]],
    "failed": [1, 3],
}


def test_cli_tps_reconfigures_four_drones_that_lost_two(tmp_path: Path) -> None:
    path = _write(tmp_path, SQUARE)
    res = CliRunner().invoke(app, ["reconfigure", str(path), "--method", "tps", "--json"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    drones = [row["drone"] for row in out["assignment"]]
    chosen = [row["slot"] for row in out["assignment"]]
    assert drones == [0, 2]
    assert len(set(chosen)) == 2 and all(0 <= j < 4 for j in chosen)
    prob = load_problem(path)
    p, s = prob.positions[drones], prob.slots
    got = float(np.sum((s[chosen] - p) ** 2))
    assert got == pytest.approx(_least_squares_by_enumeration(p, s), rel=1e-12)
    for row, j in zip(out["assignment"], chosen, strict=True):
        np.testing.assert_allclose(row["target"], s[j])


def _run_cli(*args: str, timeout: float = 120.0) -> subprocess.CompletedProcess[str]:
    """``formflight ARGS`` in its own process group, ended on every path."""
    return formflight(*args, timeout=timeout)


@pytest.mark.parametrize(
    ("override", "words"),
    [
        ({"slots": [[0.0, 0.0], [2.0, 0.0], [0.0, 0.0, 0.0], [0.0, 2.0]]}, "slots[2]"),
        ({"positions": [[1e200, 0.0], [2.0, 0.2], [2.1, 2.0], [0.0, 1.9]]}, "positions[0][0]"),
    ],
)
def test_problem_file_with_coincident_slots_or_huge_coordinates_is_rejected(
    tmp_path: Path, override: dict, words: str
) -> None:
    path = _write(tmp_path, SQUARE | override)
    with pytest.raises(InputFileError, match=words.replace("[", r"\[").replace("]", r"\]")):
        load_problem(path)
    res = _run_cli("reconfigure", str(path), "--method", "tps")
    assert res.returncode == 2
    assert "Traceback" not in res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and words in lines[0], res.stderr


@pytest.mark.parametrize("d", [2, 3])
def test_reduced_tps_refuses_centres_that_do_not_span_the_space(d):
    # d + 1 centres on one line (2D) or d + 1 on one plane (3D) leave the affine
    # part of the reduced fit undetermined; the full point set spans the space.
    rng = np.random.default_rng(4)
    source = rng.uniform(0.0, 10.0, (20, d))
    flat = source[: d + 1].copy()
    flat[:, -1] = 1.0  # all on y = 1 (2D) or z = 1 (3D)
    with pytest.raises(AssignmentError, match=f"must span {d}D"):
        fit_tps_reduced(source, source, flat)
    # The same count of centres in general position fits, and reproduces an affine map.
    affine = source @ np.diag(np.arange(1.0, d + 1.0)) + 0.5
    warp = fit_tps_reduced(source, affine, source[: d + 1])
    assert np.allclose(warp(source), affine, atol=1e-9)
