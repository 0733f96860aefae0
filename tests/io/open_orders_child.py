"""Child process for ``test_open_orders``: replays open/load/save orders on result files.

Usage: ``python open_orders_child.py WORKDIR WORD...``. ``WORKDIR`` holds
``source.nc`` (the file under test) and ``result.pkl`` (the ``SimResult`` it
was written from, pickled, so the expectation does not come through netCDF).
Each word runs on its own copy of ``source.nc`` (a file of its own to HDF5),
letter by letter, then opens the copy once more and reads every handle it kept:

``O``  ``xr.open_dataset(copy)`` with xarray's default engine, kept open (lazy)
``R``  read all the data of the newest kept handle
``C``  close the oldest kept handle
``W``  ``with xr.open_dataset(copy) as ds: ds.load()``
``L``  ``xr.load_dataset(copy)``
``F``  ``formflight.load(copy)``
``S``  ``formflight.save(result, copy)`` over the same file
``D``  ``formflight.save`` to a different file, ``formflight.load`` it, and keep it open

Every dataset and result read is compared with the pickled result; a mismatch
exits with status 1, a crash with the signal's status. Prints ``ok N`` after N words.
"""

from __future__ import annotations

import pickle
import shutil
import sys
from pathlib import Path

import numpy as np
import xarray as xr

import formflight
from formflight.result import SimResult

ARRAYS = ("time", "states", "setpoints", "inputs", "rotor_thrusts")


def check_dataset(ds: xr.Dataset, expected: SimResult, where: str) -> None:
    for name in ARRAYS:
        got = ds["time"].values if name == "time" else ds[name].values
        if not np.array_equal(got, getattr(expected, name)):
            raise AssertionError(f"{where}: {name} differs")
    if [str(d) for d in ds["drone"].values] != list(expected.drone_ids):
        raise AssertionError(f"{where}: drone ids {ds['drone'].values!r}")
    if ds.attrs["scenario_text"] != expected.scenario_text:
        raise AssertionError(f"{where}: scenario_text differs")


def check_result(got: SimResult, expected: SimResult, where: str) -> None:
    for name in ARRAYS:
        if not np.array_equal(getattr(got, name), getattr(expected, name)):
            raise AssertionError(f"{where}: {name} differs")
    same = (got.drone_ids, got.plant, got.events, got.scenario_text) == (
        expected.drone_ids,
        expected.plant,
        expected.events,
        expected.scenario_text,
    )
    if not same:
        raise AssertionError(f"{where}: ids, plant, events or scenario text differ")


def replay(word: str, path: Path, other: Path, expected: SimResult) -> None:
    kept: list[xr.Dataset] = []
    try:
        for i, op in enumerate(word + "O"):
            where = f"{word}[{i}]={op}"
            if op == "O":
                kept.append(xr.open_dataset(path))
            elif op == "R" and kept:
                check_dataset(kept[-1].load(), expected, where)
            elif op == "C" and kept:
                kept.pop(0).close()
            elif op == "W":
                with xr.open_dataset(path) as ds:
                    check_dataset(ds.load(), expected, where)
            elif op == "L":
                check_dataset(xr.load_dataset(path), expected, where)
            elif op == "F":
                check_result(formflight.load(path), expected, where)
            elif op == "S":
                formflight.save(expected, path)
            elif op == "D":
                formflight.save(expected, other)
                check_result(formflight.load(other), expected, where)
                kept.append(xr.open_dataset(other))
        for ds in kept:
            check_dataset(ds.load(), expected, f"{word}: a kept handle at the end")
    finally:
        for ds in kept:
            ds.close()


def main(argv: list[str]) -> int:
    work, words = Path(argv[0]), argv[1:]
    expected = pickle.loads((work / "result.pkl").read_bytes())
    for n, word in enumerate(words):
        path = work / f"{n}.nc"
        shutil.copyfile(work / "source.nc", path)
        print(word, flush=True)
        replay(word, path, work / f"{n}-other.nc", expected)
    print(f"ok {len(words)}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
