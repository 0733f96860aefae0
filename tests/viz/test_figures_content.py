"""What the trajectory and reformation figures draw: the run's data, not pixels.

The figures' artists are read back (a 3D line's ``get_data_3d``, an arrow's
ends, the tree links) and compared with the run's arrays, its ``slot_move``
events, and trees written out by hand from the scenario file.
"""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.text import Annotation

from formflight.io.scenario import load_scenario
from formflight.result import SimResult
from formflight.simulation import run
from formflight.viz import plots
from formflight.viz.runinfo import run_info

# The tree of scenarios/engine-failure.toml, (parent, child) by name, as the file lists it.
FILE_TREE = {
    ("L", "S1"), ("L", "S2"), ("L", "S3"),
    ("S1", "F1"), ("S1", "F2"),
    ("S2", "F3"), ("S2", "F4"),
    ("S3", "F5"), ("S3", "F6"),
}  # fmt: skip
# After S1 loses an engine (15 s) and F1 moves up into its slot (15.3 s): F1 holds S1's
# links, and F1's own slot, now empty, has none.
REFORMED_TREE = {
    ("L", "F1"), ("L", "S2"), ("L", "S3"),
    ("F1", "F2"),
    ("S2", "F3"), ("S2", "F4"),
    ("S3", "F5"), ("S3", "F6"),
}  # fmt: skip


@pytest.fixture(scope="module")
def engine_failure() -> SimResult:
    """The built-in engine-failure run (34 s, 10 drones, one slot move)."""
    result = run(load_scenario("engine-failure"))
    ids = result.drone_ids
    # What the hand-written trees above assume about the run.
    failures = [(e.time, ids[e.drone]) for e in result.events if e.kind == "rotor_failure"]
    moves = [(e.time, ids[e.drone], e.detail) for e in result.events if e.kind == "slot_move"]
    assert failures == [(15.0, "S1")]
    assert len(moves) == 1 and moves[0][1] == "F1" and moves[0][2].startswith("slot F1 -> S1")
    return result


def _named(pairs: object, ids: tuple[str, ...]) -> set[tuple[str, str]]:
    return {(ids[int(a)], ids[int(b)]) for a, b in pairs}  # type: ignore[attr-defined]


def _slot_offsets(result: SimResult) -> dict[str, np.ndarray]:
    """Each slot's place relative to the leader [m]: the offsets summed up the file's tree."""
    drones = {d.id: d for d in load_scenario("engine-failure").drones}

    def offset(name: str) -> np.ndarray:
        d = drones[name]
        return np.zeros(3) if d.parent is None else offset(d.parent) + np.asarray(d.offset)

    return {name: offset(name) for name in result.drone_ids}


# --- trajectories ------------------------------------------------------------------------


def test_each_trajectory_line_is_that_drones_positions(formation_result: SimResult) -> None:
    r = formation_result
    ax = plots.trajectories_figure(r).axes[0]
    lines = ax.get_lines()
    for i in range(r.n_drones):  # the paths come first, one per drone, in drone order
        np.testing.assert_array_equal(np.array(lines[i].get_data_3d()), r.positions[:, i].T)
        assert lines[i].get_label() == r.drone_ids[i]


def test_trajectory_tree_links_are_the_tree_flown_at_each_snapshot(
    engine_failure: SimResult,
) -> None:
    r = engine_failure
    ax = plots.trajectories_figure(r).axes[0]
    links = ax.get_lines()[r.n_drones :]
    # Four instants evenly spread over the log, first and last included: 0, 11.33, 22.67, 34 s.
    snaps = np.round(np.linspace(0, len(r.time) - 1, 4)).astype(int)
    drawn: dict[int, set[tuple[str, str]]] = {int(k): set() for k in snaps}
    for line in links:
        ends = np.array(line.get_data_3d()).T  # (2, 3): the two drones' positions
        (k,) = [k for k in snaps if any((r.positions[k] == ends[0]).all(axis=1))]
        a = int(np.flatnonzero((r.positions[k] == ends[0]).all(axis=1))[0])
        b = int(np.flatnonzero((r.positions[k] == ends[1]).all(axis=1))[0])
        drawn[int(k)].add((r.drone_ids[a], r.drone_ids[b]))
    assert sum(len(v) for v in drawn.values()) == len(links)  # no link drawn twice
    info = run_info(r)
    for k, pairs in drawn.items():
        t = float(r.time[k])
        assert pairs == _named(info.edges(t), r.drone_ids), t
        assert pairs == (FILE_TREE if t < 15.0 else REFORMED_TREE), t


# --- reformation -------------------------------------------------------------------------


def _arrows(ax) -> list[Annotation]:  # type: ignore[no-untyped-def]
    return [t for t in ax.texts if isinstance(t, Annotation) and t.arrow_patch is not None]


def test_reformation_arrows_are_the_runs_slot_moves(engine_failure: SimResult) -> None:
    r = engine_failure
    ax = plots.reformation_figure(r).axes[0]
    moves = [e for e in r.events if e.kind == "slot_move"]
    arrows = _arrows(ax)
    # docs/report.md: an arrow for every drone that moved over 0.1 m relative to the leader;
    # in this run, settled by the end, those are the drones that changed slots.
    assert len(arrows) == len(moves)
    # Before: the last sample at or before the failure (15 s); after: the last sample. Both
    # relative to the drone in the leader's slot (L throughout: the leader did not fail).
    k0 = int(np.flatnonzero(r.time <= 15.0)[-1])
    slots = _slot_offsets(r)
    for arrow, move in zip(arrows, moves, strict=True):
        d = move.drone
        tail = r.positions[k0, d] - r.positions[k0, 0]
        tip = r.positions[-1, d] - r.positions[-1, 0]
        np.testing.assert_array_equal(arrow.xyann, tail[:2])
        np.testing.assert_array_equal(arrow.xy, tip[:2])
        # From the slot it held to the one the event names (F1 -> S1), within the tracking
        # error of the flight (the formation is flying at 15 s; it has settled by 34 s).
        np.testing.assert_allclose(tail[:2], slots["F1"][:2], atol=0.1)
        np.testing.assert_allclose(tip[:2], slots["S1"][:2], atol=0.01)
        # The event's distance is the slots' distance: sqrt(1^2 + 0.5^2) m from the offsets.
        assert float(move.detail.split(", ")[1].removesuffix(" m")) == pytest.approx(
            np.hypot(1.0, 0.5), abs=1e-6
        )


def test_reformation_trees_are_the_file_tree_and_the_reformed_tree(
    engine_failure: SimResult,
) -> None:
    r = engine_failure
    ax = plots.reformation_figure(r).axes[0]
    k0 = int(np.flatnonzero(r.time <= 15.0)[-1])
    before = r.positions[k0] - r.positions[k0, 0]
    after = r.positions[-1] - r.positions[-1, 0]

    def pairs(colour: str, rel: np.ndarray) -> set[tuple[str, str]]:
        found = set()
        for line in ax.get_lines():
            if line.get_color() != colour:
                continue
            ends = line.get_xydata()
            a, b = (int(np.flatnonzero((rel[:, :2] == p).all(axis=1))[0]) for p in ends)
            found.add((r.drone_ids[a], r.drone_ids[b]))
        return found

    # "tree before" (light grey): the tree flown before the failure, S1 still in it.
    assert pairs("0.75", before) == FILE_TREE
    # "tree after" (dark grey): the tree at the end, and what run_info says was flown then.
    assert pairs("0.25", after) == REFORMED_TREE
    assert REFORMED_TREE == _named(run_info(r).edges(float(r.time[-1])), r.drone_ids)
