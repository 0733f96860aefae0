"""The one atomic-write helper: a target is either its old self or wholly new, never half."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from formflight._atomic import atomic_path, atomic_paths, replace_together, temporary_name


def _listing(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


def test_the_target_appears_only_when_the_block_succeeds(tmp_path: Path) -> None:
    target = tmp_path / "result.nc"
    with atomic_path(target) as tmp:
        assert tmp.parent == tmp_path and tmp.name.startswith(".") and tmp.suffix == ".nc"
        assert str(os.getpid()) in tmp.name
        tmp.write_text("new")
        assert not target.exists()
    assert target.read_text() == "new"
    assert _listing(tmp_path) == ["result.nc"]


def test_an_error_leaves_the_old_file_and_no_temporary(tmp_path: Path) -> None:
    target = tmp_path / "figure.png"
    target.write_text("old")
    with pytest.raises(RuntimeError, match="half written"), atomic_path(target) as tmp:
        tmp.write_text("ne")
        raise RuntimeError("half written")
    assert target.read_text() == "old"
    assert _listing(tmp_path) == ["figure.png"]


def test_an_interrupt_leaves_the_old_file_too(tmp_path: Path) -> None:
    target = tmp_path / "a.gif"
    target.write_text("old")
    with pytest.raises(KeyboardInterrupt), atomic_path(target) as tmp:
        tmp.write_text("new")
        raise KeyboardInterrupt
    assert target.read_text() == "old" and _listing(tmp_path) == ["a.gif"]


def test_several_targets_are_replaced_together_or_not_at_all(tmp_path: Path) -> None:
    nc, js = tmp_path / "result.nc", tmp_path / "metrics.json"
    nc.write_text("old nc")
    js.write_text("old js")
    with pytest.raises(ValueError), atomic_paths(nc, js) as (a, b):
        a.write_text("new nc")  # the first is written, the second fails
        raise ValueError
    assert (nc.read_text(), js.read_text()) == ("old nc", "old js")
    with atomic_paths(nc, js) as (a, b):
        a.write_text("new nc")
        b.write_text("new js")
    assert (nc.read_text(), js.read_text()) == ("new nc", "new js")
    assert _listing(tmp_path) == ["metrics.json", "result.nc"]


def test_a_folder_replaces_a_folder_of_the_same_name_whole(tmp_path: Path) -> None:
    old = tmp_path / "plots"
    old.mkdir()
    (old / "stale.png").write_text("x")
    new = temporary_name(old, "part")
    new.mkdir()
    (new / "fresh.png").write_text("y")
    replace_together([(new, old)])
    assert _listing(old) == ["fresh.png"] and not new.exists()
