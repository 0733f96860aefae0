"""``SimResult.to_xarray``: the dataset a result file holds, its status codes as CF flags.

The CF conventions (section 3.5, flags) describe a coded variable by
``flag_values`` and ``flag_meanings``, a blank-separated list in the same
order; a reader decodes a code by its position. Checked against the codes
``formflight.result`` defines, and against what xarray's own reader gets back
from the file ``save`` wrote.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import xarray as xr

import formflight
from formflight import result as R
from formflight.io.results import save, to_dataset

CODES = {"flying": R.FLYING, "landed": R.LANDED, "crashed": R.CRASHED}
CODES |= {"diverged": R.DIVERGED, "falling": R.FALLING}


@pytest.fixture(scope="module")
def flown() -> formflight.SimResult:
    """Ten drones landing on a deck: landed drones, drones on the deck, events."""
    scenario = formflight.load_scenario("moving-platform-landing")
    return formflight.run(scenario.replace(duration=17.0))


def test_the_status_flags_are_the_status_codes_by_name(flown: formflight.SimResult) -> None:
    status = flown.to_xarray()["status"]
    values = [int(v) for v in status.attrs["flag_values"]]
    meanings = status.attrs["flag_meanings"].split(" ")
    assert dict(zip(meanings, values, strict=True)) == CODES
    assert meanings == list(R.STATUS_NAMES)
    assert status.dtype == status.attrs["flag_values"].dtype  # CF: same type as the data


def test_a_drones_status_decodes_to_its_name(flown: formflight.SimResult) -> None:
    ds = flown.to_xarray()
    meanings = ds["status"].attrs["flag_meanings"].split()
    decoded = [meanings[list(ds["status"].attrs["flag_values"]).index(c)] for c in ds["status"]]
    assert decoded == [R.STATUS_NAMES[c] for c in flown.status]
    assert "landed" in decoded  # the fixture exercises more than the default code


def test_on_deck_is_a_flag_variable_too(flown: formflight.SimResult) -> None:
    on_deck = flown.to_xarray()["on_deck"]
    assert on_deck.attrs["flag_meanings"].split() == ["not_on_deck", "on_deck"]
    assert list(on_deck.attrs["flag_values"]) == [0, 1]
    assert flown.on_deck is not None
    assert on_deck.values.astype(bool).tolist() == flown.on_deck.tolist()


def test_the_saved_file_reads_back_as_to_xarray(
    flown: formflight.SimResult, tmp_path: Path
) -> None:
    ds = flown.to_xarray()
    path = save(flown, tmp_path / "r.nc")
    back = xr.load_dataset(path)
    xr.testing.assert_identical(back, ds)
    # Identical includes the attributes: the flags survive the file.
    np.testing.assert_array_equal(back["status"].attrs["flag_values"], np.arange(5))
    assert len(ds["event"]) == len(flown.events) > 0


def test_save_writes_the_one_builder(flown: formflight.SimResult) -> None:
    xr.testing.assert_identical(to_dataset(flown), flown.to_xarray())


def test_to_xarray_labels_the_arrays_of_the_result(flown: formflight.SimResult) -> None:
    ds = flown.to_xarray()
    z = ds["states"].sel(drone=flown.drone_ids[3], state="z").values
    np.testing.assert_array_equal(z, flown.positions[:, 3, 2])
    assert ds["setpoints"].sel(setpoint="yaw").shape == (len(flown.time), flown.n_drones)
    assert ds.attrs["format"] == "formflight-result"
