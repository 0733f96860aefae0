"""Fingerprints of every built-in scenario's run, to keep refactors bit-for-bit.

``python -m tests.simulation.golden [--missing]`` records them (or only the runs
not yet recorded) in ``tests/data/golden.json``
from the code as it is; ``test_golden.py`` flies every built-in case again and
compares. A fingerprint is the SHA-256 of each logged array's bytes plus the
metrics as JSON, so a change in the last bit of any sample shows, and the
metrics name where it went.
"""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

GOLDEN = Path(__file__).resolve().parents[1] / "data" / "golden.json"
ARRAYS = ("time", "states", "setpoints", "inputs", "rotor_thrusts", "status", "touchdown_time")


CONTROLLERS = ("lqr", "smc")


def builtin_runs() -> list[tuple[str, str, str]]:
    """(built-in name, case, controller) for every case of every built-in, both laws."""
    from formflight.io.scenario import builtin_names, load_scenario

    return [
        (name, case, controller)
        for name in builtin_names()
        for case in load_scenario(name).cases
        for controller in CONTROLLERS
    ]


def key(name: str, case: str, controller: str) -> str:
    return f"{name}:{case}:{controller}"


def fingerprint(name: str, case: str, controller: str) -> dict[str, Any]:
    """One built-in case flown with one law: array hashes, events, metrics."""
    import formflight
    from formflight.io.scenario import load_scenario

    result = formflight.run(load_scenario(name, case), controller=controller)
    hashes = {
        key: hashlib.sha256(np.ascontiguousarray(getattr(result, key)).tobytes()).hexdigest()
        for key in ARRAYS
    }
    events = [[e.time, e.kind, e.drone, e.detail] for e in result.events]
    metrics = formflight.summarize(result).to_dict()
    return {"hashes": hashes, "events": events, "metrics": metrics}


def platform() -> str:
    """The CPU model and the versions that fix the last bits of a run."""
    import platform as _platform
    from importlib.metadata import version

    cpu = _platform.processor() or _platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            names = [ln.split(":", 1)[1].strip() for ln in f if ln.startswith("model name")]
        cpu = names[0] if names else cpu
    except OSError:
        pass
    versions = ", ".join(f"{d} {version(d)}" for d in ("numpy", "numba", "scipy"))
    return f"{cpu}; Python {sys.version.split()[0]}; {versions}"


def record(path: Path = GOLDEN, missing_only: bool = False) -> None:
    """Record every built-in run, or (``missing_only``) only those not yet recorded:
    a new scenario's, leaving the others' records as they are."""
    old = json.loads(path.read_text()) if missing_only and path.exists() else {}
    if old and old.get("platform") != platform():
        raise SystemExit(f"{path} was recorded on {old['platform']}, not here")
    golden = {key(*run): old.get(key(*run)) or fingerprint(*run) for run in builtin_runs()}
    golden["platform"] = platform()  # type: ignore[assignment]
    path.write_text(json.dumps(golden, indent=1, sort_keys=True) + "\n")


if __name__ == "__main__":
    args = [a for a in sys.argv[1:] if a != "--missing"]
    record(Path(args[0]) if args else GOLDEN, missing_only="--missing" in sys.argv)
