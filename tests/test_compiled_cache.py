"""The compiled cache follows every source a compiled function inlines.

numba checks a cached function only against the file that defines it. These
tests edit a file that a compiled function inlines (not the file that
defines it), keep its size and give it back its modification time, the worst
case for numba's own check, and require the next run to compile the edited
code. The expectation is the source run as plain Python (``NUMBA_DISABLE_JIT``),
which no cache can touch.
"""

from __future__ import annotations

import json
import os
import shutil
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import formflight
from formflight import _cache
from tests.processes import run_in_group

PACKAGE = Path(formflight.__file__).resolve().parent
TIMEOUT_S = 600  # a cold compile of the whole loop on a busy two-core machine
# Compiled and interpreted runs of the same source differ by rounding only
# (fastmath's FMA contraction and reciprocals, over at most a few hundred
# steps), far below this; the edits below change the numbers by order one.
RTOL = 1e-9

# One LQR-I step of the step-response design for a drone 0.3 m above and
# 0.2 m beside its setpoint. laws._apply_all (control/laws.py) inlines
# control/lqr.py's law.
LAW = """
import json, os
import numpy as np
import formflight
from formflight.control import apply, laws
from formflight.io.controller import design_controller
from formflight.dynamics import layout as L

s = formflight.load_scenario("step-response")
design = design_controller(s.controller, s.model, s.simulation.dt_control)
x = np.zeros((1, L.N_STATE))
x[0, L.X], x[0, L.Z] = 0.2, 5.3
sp = np.array([[0.0, 0.0, 5.0, 0.0]])
u, mem = apply(design, x, sp, np.zeros((1, design.memory_size)), s.simulation.dt_control)
stats = getattr(laws._apply_all, "stats", None)  # a plain function without the JIT
print(json.dumps({
    "package": os.path.dirname(formflight.__file__),
    "cache": os.environ["NUMBA_CACHE_DIR"],
    "numbers": [*u.ravel().tolist(), *mem.ravel().tolist()],
    "hits": stats and sum(stats.cache_hits.values()),
    "misses": stats and sum(stats.cache_misses.values()),
}))
"""
# Its one term for the height error, eq. (44); the edit flips its sign.
LAW_FILE = "control/lqr.py"
LAW_TERM = "acc -= gains[row + L.Z] * (x[L.Z] - sp[L.SP_Z])"
LAW_EDIT = "acc += gains[row + L.Z] * (x[L.Z] - sp[L.SP_Z])"

# 0.2 s of the step-response drone hovering (its only waypoint the start):
# simulation/kernel.py's loop inlines dynamics/model.py's eq. (1).
SIMULATION = """
import dataclasses, json, os
import formflight
from formflight.simulation import kernel

s = formflight.load_scenario("step-response")
drones = tuple(
    dataclasses.replace(d, waypoint_times=d.waypoint_times[:1],
                        waypoint_setpoints=d.waypoint_setpoints[:1])
    for d in s.drones
)
result = formflight.run(s.replace(duration=0.2, drones=drones))
stats = getattr(kernel._serial_nonlinear, "stats", None)
print(json.dumps({
    "package": os.path.dirname(formflight.__file__),
    "cache": os.environ["NUMBA_CACHE_DIR"],
    "numbers": result.states[-1].ravel().tolist(),
    "hits": stats and sum(stats.cache_hits.values()),
    "misses": stats and sum(stats.cache_misses.values()),
}))
"""
# The thrust term of the vertical body acceleration; flipped, thrust adds to gravity.
MODEL_FILE = "dynamics/model.py"
MODEL_TERM = "g * cth * cph - thrust * inv_m"
MODEL_EDIT = "g * cth * cph + thrust * inv_m"


def _copy_package(tmp_path: Path) -> Path:
    """A copy of the package under test in ``tmp_path/site``, without its caches."""
    site = tmp_path / "site"
    shutil.copytree(PACKAGE, site / "formflight", ignore=shutil.ignore_patterns("__pycache__"))
    return site


def _edit_keeping_size_and_mtime(path: Path, old: str, new: str) -> None:
    """Replace ``old`` (there once) by ``new`` of the same length; restore the file's times."""
    before = path.stat()
    text = path.read_text()
    assert text.count(old) == 1, f"{path} no longer has {old!r} once: update this test"
    assert len(old.encode()) == len(new.encode())
    path.write_text(text.replace(old, new))
    os.utime(path, ns=(before.st_atime_ns, before.st_mtime_ns))
    after = path.stat()
    assert (after.st_size, after.st_mtime_ns) == (before.st_size, before.st_mtime_ns)


def _run(site: Path, cache: Path, script: str, interpreted: bool = False) -> dict:
    """Run ``script`` with the copy in ``site`` first on the path; its last line as JSON."""
    env = {k: v for k, v in os.environ.items() if not k.startswith("NUMBA_")}
    env.update(PYTHONPATH=str(site), NUMBA_CACHE_DIR=str(cache), PYTHONDONTWRITEBYTECODE="1")
    if interpreted:
        env["NUMBA_DISABLE_JIT"] = "1"
    res = run_in_group([sys.executable, "-c", textwrap.dedent(script)], TIMEOUT_S, site, env)
    stdout, stderr = res.stdout, res.stderr
    assert res.returncode == 0, stderr
    out = json.loads(stdout.strip().splitlines()[-1])
    assert Path(out["package"]).resolve() == (site / "formflight").resolve()
    return out


def _check_edit_recompiles(tmp_path: Path, script: str, file: str, old: str, new: str) -> None:
    site = _copy_package(tmp_path)
    cache = tmp_path / "cache"
    first = _run(site, cache, script)
    assert (first["hits"], first["misses"]) == (0, 1)  # a fresh cache: compiled
    again = _run(site, cache, script)
    assert (again["hits"], again["misses"]) == (1, 0)  # unchanged sources: loaded
    assert again["numbers"] == first["numbers"]
    plain = _run(site, cache, script, interpreted=True)
    np.testing.assert_allclose(first["numbers"], plain["numbers"], rtol=RTOL, atol=RTOL)

    _edit_keeping_size_and_mtime(site / "formflight" / file, old, new)
    edited = _run(site, cache, script)
    plain_edited = _run(site, cache, script, interpreted=True)
    # The edit matters for this input (the plain source's numbers move) ...
    assert not np.allclose(plain_edited["numbers"], plain["numbers"], rtol=1e-3, atol=1e-6)
    # ... and the compiled run is the edited source, compiled afresh.
    np.testing.assert_allclose(edited["numbers"], plain_edited["numbers"], rtol=RTOL, atol=RTOL)
    assert (edited["hits"], edited["misses"]) == (0, 1)
    # Where: a keyed folder inside the user's NUMBA_CACHE_DIR, the same while the
    # sources are, another for the edited ones.
    assert Path(first["cache"]).parent == cache
    assert again["cache"] == first["cache"] != edited["cache"]


def test_an_edit_to_an_inlined_law_recompiles_the_function_that_inlines_it(
    tmp_path: Path,
) -> None:
    _check_edit_recompiles(tmp_path, LAW, LAW_FILE, LAW_TERM, LAW_EDIT)


@pytest.mark.skipif(
    os.environ.get("FORMFLIGHT_SLOW_TESTS") != "1",
    reason="compiles the whole loop twice (minutes); set FORMFLIGHT_SLOW_TESTS=1",
)
def test_an_edit_to_the_plant_model_changes_a_cached_simulation(tmp_path: Path) -> None:
    _check_edit_recompiles(tmp_path, SIMULATION, MODEL_FILE, MODEL_TERM, MODEL_EDIT)


def test_the_key_follows_every_source_byte_not_sizes_or_times(tmp_path: Path) -> None:
    package = _copy_package(tmp_path) / "formflight"
    key = _cache.source_key(package)
    assert _cache.source_key(package) == key  # the same bytes, the same key
    model = package / MODEL_FILE
    _edit_keeping_size_and_mtime(model, MODEL_TERM, MODEL_EDIT)
    assert _cache.source_key(package) != key
    _edit_keeping_size_and_mtime(model, MODEL_EDIT, MODEL_TERM)
    assert _cache.source_key(package) == key
    # A new module counts once compiled code imports it, even inside a function.
    (package / "dynamics" / "extra.py").write_text("SCALE = 1.0\n")
    assert _cache.source_key(package) == key
    with model.open("a") as f:
        f.write("\n\ndef _late():\n    from formflight.dynamics.extra import SCALE\n")
    edited = _cache.source_key(package)
    assert edited != key
    (package / "dynamics" / "extra.py").write_text("SCALE = 2.0\n")
    assert _cache.source_key(package) != edited


def test_the_key_ignores_what_no_compiled_code_reaches(tmp_path: Path) -> None:
    package = _copy_package(tmp_path) / "formflight"
    sources = {p.relative_to(package).as_posix() for p in _cache.compiled_sources(package)}
    # The loop and what it inlines are in; the command line and the plots are not.
    assert {"simulation/kernel.py", "dynamics/model.py", "control/lqr.py", "_jit.py"} <= sources
    assert not any(s.startswith(("cli/", "viz/")) for s in sources)
    key = _cache.source_key(package)
    with (package / "cli" / "app.py").open("a") as f:
        f.write("\n# an edit to the command line\n")
    assert _cache.source_key(package) == key


def test_the_folder_is_keyed_inside_a_users_numba_cache_dir_and_not_nested(
    tmp_path: Path,
) -> None:
    user = tmp_path / "numba"
    assert _cache.cache_root({"NUMBA_CACHE_DIR": str(user)}) == user
    # What a formflight parent process sets, as its children inherit it.
    keyed = user / "formflight-0123456789abcdef"
    assert _cache.cache_root({"NUMBA_CACHE_DIR": str(keyed)}) == user
    folder = _cache.keyed_folder({"NUMBA_CACHE_DIR": str(user)})
    assert folder == user / ("formflight-" + _cache.source_key())
    # In a child process, or imported again: the same folder.
    assert _cache.keyed_folder({"NUMBA_CACHE_DIR": str(folder)}) == folder


def test_prune_keeps_the_most_recently_used_keyed_folders(tmp_path: Path) -> None:
    names = [f"formflight-{i:016x}" for i in range(7)]
    for age, name in enumerate(names):  # names[0] used last
        (tmp_path / name).mkdir()
        os.utime(tmp_path / name, (1e9 - 60 * age, 1e9 - 60 * age))
    (tmp_path / "someone-else").mkdir()
    current = tmp_path / names[-1]  # the oldest, in use now
    _cache.prune(tmp_path, current, keep=4)
    left = sorted(p.name for p in tmp_path.iterdir())
    assert left == sorted([*names[:3], names[-1], "someone-else"])
