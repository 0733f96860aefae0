"""Result files round-trip exactly and are written atomically."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from formflight import __version__
from formflight.errors import ResultFileError
from formflight.io.results import load, save, to_dataset
from formflight.simulation import run
from tests.conftest import make_scenario

DRONES = """
[[drones.list]]
id = "a"
initial_position = [0.0, 0.0, 5.0]
waypoints = [{ time = 0.2, position = [0.5, 0.0, 5.0] }]

[[drones.list]]
id = "b"
initial_position = [3.0, 0.0, 5.0]
plant = { mass = 0.9 }
"""


def test_round_trip(tmp_path: Path) -> None:
    extra = '[[events]]\ntype = "wind"\nstart = 0.1\nend = 0.5\nforce = [0.1, 0.0, 0.0]\n'
    res = run(make_scenario(DRONES, duration=1.0, seed=4, extra=""))
    res = run(make_scenario(DRONES + extra, duration=1.0, seed=4))
    path = save(res, tmp_path / "result.nc")
    back = load(path)
    for name in ("time", "states", "setpoints", "inputs", "rotor_thrusts", "status"):
        np.testing.assert_array_equal(getattr(back, name), getattr(res, name))
    for name in ("touchdown_speed", "touchdown_horizontal_speed", "touchdown_position", "on_deck"):
        np.testing.assert_array_equal(getattr(back, name), getattr(res, name))
    assert back.drone_ids == ("a", "b")
    assert back.plant == res.plant
    assert back.events == res.events
    assert back.scenario_text == res.scenario_text
    assert (back.seed, back.version, back.controller) == (4, __version__, "lqr")
    assert [p.name for p in tmp_path.iterdir()] == ["result.nc"]


def test_dimensions_are_named(tmp_path: Path) -> None:
    res = run(make_scenario(DRONES, duration=0.5))
    save(res, tmp_path / "r.nc")
    with xr.open_dataset(tmp_path / "r.nc") as ds:
        assert ds["states"].dims == ("time", "drone", "state")
        assert list(ds["state"].values[-3:]) == ["x", "y", "z"]
        assert ds.attrs["scenario_name"] == "test"


def test_failed_write_leaves_nothing(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    res = run(make_scenario(DRONES, duration=0.5))

    def boom(self: xr.Dataset, path: Path, **kw: object) -> None:
        Path(path).write_bytes(b"partial")
        raise OSError("disk full")

    monkeypatch.setattr(xr.Dataset, "to_netcdf", boom)
    with pytest.raises(OSError):
        save(res, tmp_path / "result.nc")
    assert list(tmp_path.iterdir()) == []


def test_load_rejects_other_files(tmp_path: Path) -> None:
    with pytest.raises(ResultFileError, match="no such file"):
        load(tmp_path / "none.nc")
    junk = tmp_path / "junk.nc"
    junk.write_text("not netcdf")
    with pytest.raises(ResultFileError, match="not a readable netCDF file"):
        load(junk)
    xr.Dataset({"a": ("x", [1.0])}).to_netcdf(tmp_path / "other.nc")
    with pytest.raises(ResultFileError, match="not a formflight result"):
        load(tmp_path / "other.nc")


def test_a_file_from_before_the_deck_still_loads(tmp_path: Path) -> None:
    res = run(make_scenario(DRONES, duration=0.5))
    ds = to_dataset(res).drop_vars(["touchdown_horizontal_speed", "touchdown_position", "on_deck"])
    ds.to_netcdf(tmp_path / "old.nc", engine="netcdf4")
    back = load(tmp_path / "old.nc")
    assert back.on_deck is None and back.touchdown_position is None
    np.testing.assert_array_equal(back.states, res.states)
