"""Mutation testing of formflight's numerical core: do the tests notice a small bug?

Each mutant is a copy of ``src/`` with exactly one small edit (one operator
applied at one place of one file). The tests mapped to that file's package
run against the copy; a failing test run *kills* the mutant, a passing one
lets it *survive* (a test gap, or an equivalent mutant that no test could
tell apart). Run by ``make mutants``; not part of ``make test``.

Why our own harness and not mutmut or cosmic-ray: most of the code under
test is compiled by numba with ``cache=True``. mutmut 3 rewrites functions
into trampolines that dispatch on an environment variable and records which
tests reach them through coverage; numba cannot compile the trampolines and
coverage does not see inside compiled code. Both tools also share one
interpreter-side cache across mutants, while numba keeps machine code by
source file (and formflight keys its cache by a hash of the package
sources, ``formflight._cache``). Here each mutant gets its own copy of
``src`` (first on ``PYTHONPATH``, ahead of the editable install) and its
own empty ``NUMBA_CACHE_DIR``, so the compiled code is always the mutated
code. A mutant of a compiled function costs a full compile (30-60 s).

Operators (one edit each, at one AST node, the rest of the file byte for byte):

- ``arith``: ``+`` <-> ``-`` and ``*`` <-> ``/`` (binary and ``+=`` ...);
- ``compare``: ``<`` <-> ``<=`` and ``>`` <-> ``>=``;
- ``negate``: a unary minus dropped (``-x`` -> ``x``), a positive numeric
  constant negated (``c`` -> ``-c``);
- ``constant``: ``0`` -> ``1``, ``1`` -> ``0``, any other number ``c`` -> ``2c``;
- ``boolop``: ``and`` <-> ``or``;
- ``trig``: ``np.sin`` <-> ``np.cos`` (also ``math.``);
- ``return``: ``return True`` <-> ``return False``, ``return x`` -> ``return -(x)``
  for an expression ``x`` that is not a constant, tuple, list, dict or
  comparison.

Not mutated: docstrings and other strings, annotations, ``__all__``, the
message arguments of ``raise`` statements, and booleans other than returns.

Outcome of a mutant: ``killed`` (pytest exit 1, or 2 when the mutant breaks
collection, for instance an import-time error), ``timeout`` (ran past the
per-mutant limit: counted as killed, since a mutant that makes the tests
hang is detected), ``survived`` (exit 0) or ``error`` (any other exit, a
fault of the harness, not counted in the score). Score = (killed + timeout)
/ (killed + timeout + survived).

    .venv/bin/python scripts/mutants.py --max-per-module 20 --seed 0
    .venv/bin/python scripts/mutants.py --package control --list
"""

from __future__ import annotations

import argparse
import ast
import concurrent.futures
import dataclasses
import io
import json
import os
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import tokenize
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import TypeGuard

REPO = Path(__file__).resolve().parent.parent

# Package -> (source files relative to src/, tests run against its mutants).
PACKAGES: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    "dynamics": (
        ("formflight/dynamics/*.py",),
        ("tests/dynamics", "tests/simulation/test_kernel_vs_scipy.py"),
    ),
    "control": (("formflight/control/*.py",), ("tests/control",)),
    "metrics": (("formflight/metrics/*.py",), ("tests/metrics",)),
    "detection": (
        ("formflight/planning/detection.py", "formflight/planning/recovery.py"),
        (
            "tests/planning/test_detection*.py",
            "tests/planning/test_recovery.py",
            "tests/scenarios/test_engine_failure.py",
        ),
    ),
    "assignment": (
        (
            "formflight/planning/assignment.py",
            "formflight/planning/tps.py",
            "formflight/planning/_sets.py",
        ),
        (
            "tests/planning/test_reconfigure.py",
            "tests/planning/test_bottleneck_scale.py",
            "tests/planning/test_tps_*.py",
        ),
    ),
}

OPERATORS = ("arith", "compare", "negate", "constant", "boolop", "trig", "return")


@dataclasses.dataclass(frozen=True)
class Mutant:
    """One edit: ``source[start:end]`` (character offsets) becomes ``text``."""

    file: str  # relative to the source root, "/"-separated
    line: int  # 1-based line of the edit in the original file
    operator: str
    start: int
    end: int
    text: str
    original_line: str
    mutated_line: str

    @property
    def where(self) -> str:
        return f"{self.file}:{self.line}"


# ---------------------------------------------------------------- the mutator


class _Offsets:
    """(line, column) positions -> character offsets into one source string."""

    def __init__(self, source: str) -> None:
        self.source = source
        self.lines = source.splitlines(keepends=True)
        self.starts = [0]
        for text in self.lines:
            self.starts.append(self.starts[-1] + len(text))

    def char(self, line: int, col: int) -> int:
        """Offset of a tokenize position (character column)."""
        return self.starts[line - 1] + col

    def node_char(self, line: int, byte_col: int) -> int:
        """Offset of an ast position (ast columns count UTF-8 bytes)."""
        text = self.lines[line - 1] if line - 1 < len(self.lines) else ""
        return self.starts[line - 1] + len(text.encode()[:byte_col].decode(errors="replace"))

    def span(self, node: ast.AST) -> tuple[int, int]:
        return (
            self.node_char(node.lineno, node.col_offset),  # type: ignore[attr-defined]
            self.node_char(node.end_lineno, node.end_col_offset),  # type: ignore[attr-defined]
        )


def _skipped_nodes(tree: ast.AST) -> set[int]:
    """ids of nodes whose subtrees are not mutated (annotations, docstrings, messages)."""
    skip: list[ast.AST] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.arg) and node.annotation is not None:
            skip.append(node.annotation)
        elif isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef) and node.returns:
            skip.append(node.returns)
        elif isinstance(node, ast.AnnAssign):
            skip.append(node.annotation)
        elif isinstance(node, ast.Raise) and node.exc is not None:
            skip.append(node.exc)
        elif isinstance(node, ast.Assign) and any(
            isinstance(t, ast.Name) and t.id == "__all__" for t in node.targets
        ):
            skip.append(node)
    ids: set[int] = set()
    for root in skip:
        ids.update(id(n) for n in ast.walk(root))
    return ids


_ARITH = {"+": "-", "-": "+", "*": "/", "/": "*"}
_AUG = {"+=": "-=", "-=": "+=", "*=": "/=", "/=": "*="}
_COMPARE = {"<": "<=", "<=": "<", ">": ">=", ">=": ">"}
_BOOL = {"and": "or", "or": "and"}
_TRIG = {"sin": "cos", "cos": "sin"}


def _number_text(value: float | int) -> str:
    return repr(value)


def _constant_replacement(value: float | int) -> float | int:
    if value == 0:
        return type(value)(1)
    if value == 1:
        return type(value)(0)
    return value * 2


def mutants_of(source: str, file: str = "<src>") -> list[Mutant]:
    """Every mutant of one file's source, in source order (see the module docstring)."""
    tree = ast.parse(source)
    off = _Offsets(source)
    skip = _skipped_nodes(tree)
    tokens = [
        t
        for t in tokenize.generate_tokens(io.StringIO(source).readline)
        if t.type in (tokenize.OP, tokenize.NAME)
    ]
    token_at = [(off.char(*t.start), off.char(*t.end), t.string) for t in tokens]

    def token_between(lo: int, hi: int, table: dict[str, str]) -> tuple[int, int, str] | None:
        """The first operator token of ``table`` in [lo, hi) (skips parentheses, comments)."""
        for s, e, text in token_at:
            if s >= lo and e <= hi and text in table:
                return s, e, text
            if s >= hi:
                break
        return None

    edits: list[tuple[int, int, str, str]] = []  # start, end, text, operator

    def swap_token(lo: int, hi: int, table: dict[str, str], operator: str) -> None:
        found = token_between(lo, hi, table)
        if found is not None:
            s, e, text = found
            edits.append((s, e, table[text], operator))

    # Constants that are the operand of a unary minus are handled with it.
    negated = {
        id(n.operand)
        for n in ast.walk(tree)
        if isinstance(n, ast.UnaryOp) and isinstance(n.op, ast.USub)
    }
    # On an array of known rank, axis=k and shape[k] name the same axis as
    # axis=k-ndim and shape[k-ndim]: negating them gives equivalent mutants only.
    axis_indices = _axis_index_constants(tree)
    for node in ast.walk(tree):
        if id(node) in skip:
            continue
        if isinstance(node, ast.BinOp) and isinstance(
            node.op, ast.Add | ast.Sub | ast.Mult | ast.Div
        ):
            swap_token(off.span(node.left)[1], off.span(node.right)[0], _ARITH, "arith")
        elif isinstance(node, ast.AugAssign) and isinstance(
            node.op, ast.Add | ast.Sub | ast.Mult | ast.Div
        ):
            swap_token(off.span(node.target)[1], off.span(node.value)[0], _AUG, "arith")
        elif isinstance(node, ast.Compare):
            operands = [node.left, *node.comparators]
            for a, b in zip(operands, operands[1:], strict=False):
                swap_token(off.span(a)[1], off.span(b)[0], _COMPARE, "compare")
        elif isinstance(node, ast.BoolOp):
            for a, b in zip(node.values, node.values[1:], strict=False):
                swap_token(off.span(a)[1], off.span(b)[0], _BOOL, "boolop")
        elif isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub):
            s, e = off.span(node)
            o = off.span(node.operand)[0]
            edits.append((s, o, "", "negate"))
            operand = node.operand
            if isinstance(operand, ast.Constant) and _is_number(operand.value):
                # -c: the constant operator acts on the whole literal.
                new = -_constant_replacement(operand.value)
                edits.append((s, e, _number_text(new), "constant"))
        elif isinstance(node, ast.Constant) and _is_number(node.value):
            s, e = off.span(node)
            if id(node) not in negated and node.value != 0 and id(node) not in axis_indices:
                edits.append((s, e, _number_text(-node.value), "negate"))
            if id(node) not in negated:
                edits.append((s, e, _number_text(_constant_replacement(node.value)), "constant"))
        elif (
            isinstance(node, ast.Attribute)
            and node.attr in _TRIG
            and isinstance(node.value, ast.Name)
            and node.value.id in ("np", "numpy", "math")
        ):
            s, e = off.span(node)
            edits.append((e - 3, e, _TRIG[node.attr], "trig"))
        elif isinstance(node, ast.Return) and node.value is not None:
            value = node.value
            s, e = off.span(value)
            if isinstance(value, ast.Constant) and isinstance(value.value, bool):
                edits.append((s, e, str(not value.value), "return"))
            elif not isinstance(
                value,
                ast.Constant | ast.Tuple | ast.List | ast.Dict | ast.Compare | ast.JoinedStr,
            ):
                edits.append((s, e, f"-({source[s:e]})", "return"))

    out: list[Mutant] = []
    for start, end, text, operator in sorted(set(edits)):
        mutated = source[:start] + text + source[end:]
        line = source.count("\n", 0, start) + 1
        first = source.rfind("\n", 0, start) + 1
        last_orig = source.find("\n", end)
        last_orig = len(source) if last_orig < 0 else last_orig
        last_mut = last_orig + len(text) - (end - start)
        out.append(
            Mutant(
                file=file,
                line=line,
                operator=operator,
                start=start,
                end=end,
                text=text,
                original_line=source[first:last_orig].strip(),
                mutated_line=mutated[first:last_mut].strip(),
            )
        )
    return out


def _axis_index_constants(tree: ast.AST) -> set[int]:
    """ids of integer constants given as ``axis=`` or used as an index of ``.shape``."""
    found: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.keyword) and node.arg == "axis":
            found.add(id(node.value))
        elif (
            isinstance(node, ast.Subscript)
            and isinstance(node.value, ast.Attribute)
            and node.value.attr == "shape"
        ):
            found.add(id(node.slice))
    return found


def _is_number(value: object) -> TypeGuard[int | float]:
    return isinstance(value, int | float) and not isinstance(value, bool)


def apply(source: str, mutant: Mutant) -> str:
    """The source with the mutant's one edit."""
    return source[: mutant.start] + mutant.text + source[mutant.end :]


# ------------------------------------------------------------------ selection


def package_files(src: Path, patterns: Iterable[str]) -> list[Path]:
    files: set[Path] = set()
    for pattern in patterns:
        files.update(p for p in src.glob(pattern) if p.is_file())
    return sorted(files)


def select(
    src: Path, patterns: Iterable[str], max_count: int | None, seed: int, name: str
) -> list[Mutant]:
    """The package's mutants; a reproducible sample of ``max_count`` when given."""
    found: list[Mutant] = []
    for path in package_files(src, patterns):
        rel = path.relative_to(src).as_posix()
        found.extend(mutants_of(path.read_text(encoding="utf-8"), rel))
    # In a random order, so that a run cut short by its budget is still a
    # random sample of the package, not its first files.
    rng = random.Random(f"{seed}:{name}")
    count = len(found) if max_count is None else min(max_count, len(found))
    return [found[i] for i in rng.sample(range(len(found)), count)]


# -------------------------------------------------------------------- running


@dataclasses.dataclass(frozen=True)
class Outcome:
    mutant: Mutant | None  # None: the unmutated baseline
    status: str  # killed, timeout, survived, error
    returncode: int | None
    seconds: float
    tail: str


def run_tests(
    src: Path,
    tests: Sequence[str],
    workdir: Path,
    cwd: Path,
    timeout: float,
    python: str = sys.executable,
) -> tuple[int | None, float, str]:
    """pytest on ``tests`` with ``src`` first on the path and a fresh numba cache.

    Returns (exit status or None on timeout, seconds, the output's tail). The
    run is its own process group, ended with SIGTERM then SIGKILL on timeout.
    """
    env = dict(os.environ)
    env["PYTHONPATH"] = str(src) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    env["NUMBA_CACHE_DIR"] = str(workdir / "numba-cache")
    env["PYTHONDONTWRITEBYTECODE"] = "1"
    cmd = [python, "-m", "pytest", *tests, "-x", "-q", "-p", "no:cacheprovider"]
    log_path = workdir / "pytest.log"
    start = time.monotonic()
    with open(log_path, "wb") as log:
        proc = subprocess.Popen(
            cmd, cwd=cwd, env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True
        )
        _LIVE.add(proc)
        try:
            code: int | None = proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            code = None
        finally:
            if proc.poll() is None:
                _end_group(proc)
            _LIVE.discard(proc)
    seconds = time.monotonic() - start
    tail = log_path.read_text(errors="replace").strip().splitlines()[-3:]
    return code, seconds, "\n".join(tail)


# The pytest runs in flight, ended by ``main`` when it is interrupted.
_LIVE: set[subprocess.Popen[bytes]] = set()


def _end_group(proc: subprocess.Popen[bytes]) -> None:
    for sig, wait in ((signal.SIGTERM, 5.0), (signal.SIGKILL, 5.0)):
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            return
        try:
            proc.wait(timeout=wait)
            return
        except subprocess.TimeoutExpired:
            continue


def status_of(code: int | None) -> str:
    if code is None:
        return "timeout"
    if code == 0:
        return "survived"
    if code in (1, 2):  # tests failed / collection (import) failed
        return "killed"
    return "error"


def run_mutant(
    mutant: Mutant | None,
    src: Path,
    tests: Sequence[str],
    scratch: Path,
    cwd: Path,
    timeout: float,
    index: int,
) -> Outcome:
    """Copy ``src`` to a fresh folder, apply the mutant, run the tests, clean up."""
    workdir = Path(tempfile.mkdtemp(prefix=f"m{index:04d}-", dir=scratch))
    try:
        copy = workdir / "src"
        shutil.copytree(src, copy, ignore=shutil.ignore_patterns("__pycache__", "*.egg-info"))
        if mutant is not None:
            path = copy / mutant.file
            mutated = apply(path.read_text(encoding="utf-8"), mutant)
            ast.parse(mutated)  # a mutant must be valid Python
            path.write_text(mutated, encoding="utf-8")
        code, seconds, tail = run_tests(copy, tests, workdir, cwd, timeout)
    finally:
        shutil.rmtree(workdir, ignore_errors=True)
    return Outcome(mutant, status_of(code), code, seconds, tail)


def expand_tests(cwd: Path, tests: Iterable[str]) -> list[str]:
    out: list[str] = []
    for t in tests:
        out.extend(sorted(str(p.relative_to(cwd)) for p in cwd.glob(t)) if "*" in t else [t])
    return out


# -------------------------------------------------------------------- reports


def summarise(outcomes: Sequence[Outcome] | Sequence[dict[str, object]]) -> dict[str, object]:
    """Counts per verdict and the score, of outcomes or of a report's mutant records."""
    statuses = [o.status if isinstance(o, Outcome) else o["status"] for o in outcomes]
    counts = {
        s: sum(status == s for status in statuses)
        for s in ("killed", "timeout", "survived", "error", "skipped")
    }
    judged = counts["killed"] + counts["timeout"] + counts["survived"]
    score = (counts["killed"] + counts["timeout"]) / judged if judged else None
    return {"mutants": len(statuses), **counts, "score": score}


def _mutant_record(o: Outcome) -> dict[str, object]:
    assert o.mutant is not None
    return {
        "where": o.mutant.where,
        "operator": o.mutant.operator,
        "original": o.mutant.original_line,
        "mutated": o.mutant.mutated_line,
        "status": o.status,
        "returncode": o.returncode,
        "line": o.mutant.line,
        "seconds": round(o.seconds, 1),
        "tail": o.tail,
    }


def table(report: dict[str, dict[str, object]]) -> str:
    head = (
        f"{'package':<12}{'mutants':>8}{'killed':>8}{'timeout':>8}"
        f"{'survived':>9}{'error':>6}{'skipped':>8}{'score':>8}"
    )
    lines = [head, "-" * len(head)]
    for name, entry in report.items():
        s = entry.get("summary", summarise([]))
        assert isinstance(s, dict)
        score = "-" if s["score"] is None else f"{100 * s['score']:.0f} %"
        lines.append(
            f"{name:<12}{s['mutants']:>8}{s['killed']:>8}{s['timeout']:>8}"
            f"{s['survived']:>9}{s['error']:>6}{s['skipped']:>8}{score:>8}"
        )
    for name, entry in report.items():
        mutants = entry.get("mutants", [])
        assert isinstance(mutants, list)
        for m in mutants:
            if m["status"] in ("survived", "error"):
                lines.append(f"{m['status']:<9}{name}: {m['where']} [{m['operator']}]")
                lines.append(f"    - {m['original']}")
                lines.append(f"    + {m['mutated']}")
    return "\n".join(lines)


def write_atomic(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


# ----------------------------------------------------------------------- main


def run_packages(
    packages: dict[str, tuple[tuple[str, ...], tuple[str, ...]]],
    src: Path,
    cwd: Path,
    max_count: int | None,
    seed: int,
    jobs: int,
    timeout: float | None,
    baseline: bool,
    progress: Callable[[str], None] = print,
    budget: float | None = None,
    on_update: Callable[[dict[str, dict[str, object]]], object] | None = None,
) -> dict[str, dict[str, object]]:
    """Run every selected mutant of each package; the per-package report.

    The mutants of the packages take turns (one of each, then the next of
    each ...), so a run stopped by ``budget`` (seconds from the start after
    which no mutant starts; the rest count as ``skipped``) still covers
    every package. ``on_update`` gets the report so far after each mutant.
    """
    start = time.monotonic()
    report: dict[str, dict[str, object]] = {}
    outcomes: dict[str, list[Outcome]] = {}
    limits: dict[str, float] = {}
    tests: dict[str, list[str]] = {}
    queue: dict[str, list[Mutant]] = {}
    with tempfile.TemporaryDirectory(prefix="formflight-mutants-") as tmp:
        scratch = Path(tmp)
        for name, (patterns, test_patterns) in packages.items():
            tests[name] = expand_tests(cwd, test_patterns)
            queue[name] = select(src, patterns, max_count, seed, name)
            outcomes[name] = []
            limit = timeout
            base_seconds = None
            if baseline:
                base = run_mutant(None, src, tests[name], scratch, cwd, timeout or 1800.0, 0)
                base_seconds = round(base.seconds, 1)
                progress(f"{name}: baseline {base.status} in {base.seconds:.0f} s")
                if base.status != "survived":
                    raise SystemExit(f"{name}: the unmutated tests do not pass:\n{base.tail}")
                if limit is None:
                    limit = 3.0 * base.seconds + 30.0
            limits[name] = limit or 600.0
            progress(f"{name}: {len(queue[name])} mutants, timeout {limits[name]:.0f} s each")
            report[name] = {
                "sources": [p.relative_to(src).as_posix() for p in package_files(src, patterns)],
                "tests": tests[name],
                "baseline_seconds": base_seconds,
                "timeout_seconds": round(limits[name], 1),
            }

        def one(name: str, mutant: Mutant, index: int) -> Outcome:
            if budget is not None and time.monotonic() - start > budget:
                return Outcome(mutant, "skipped", None, 0.0, "")
            return run_mutant(mutant, src, tests[name], scratch, cwd, limits[name], index)

        def refresh() -> None:
            for name, done in outcomes.items():
                report[name]["summary"] = summarise(done)
                report[name]["mutants"] = [_mutant_record(o) for o in done]

        turns = [
            (name, m)
            for i in range(max((len(q) for q in queue.values()), default=0))
            for name, q in queue.items()
            if i < len(q)
            for m in [q[i]]
        ]
        pool = concurrent.futures.ThreadPoolExecutor(max_workers=jobs)
        try:
            futures = [
                (name, pool.submit(one, name, m, i + 1)) for i, (name, m) in enumerate(turns)
            ]
            for name, future in futures:
                o = future.result()
                outcomes[name].append(o)
                assert o.mutant is not None
                if o.status != "skipped":
                    progress(
                        f"  {o.status:<9}{o.seconds:6.0f} s  {name}: {o.mutant.where}"
                        f" [{o.mutant.operator}]  {_first(o.mutant.mutated_line)}"
                    )
                refresh()
                if on_update is not None:
                    on_update(report)
        except BaseException:
            # Interrupted (Ctrl-C, SIGTERM): start nothing more, end the runs in flight.
            pool.shutdown(wait=False, cancel_futures=True)
            for proc in list(_LIVE):
                _end_group(proc)
            raise
        pool.shutdown()
        refresh()
    return report


def rerun_timeouts(
    report: dict[str, dict[str, object]],
    src: Path,
    cwd: Path,
    timeout: float,
    progress: Callable[[str], None] = print,
    on_update: Callable[[dict[str, dict[str, object]]], object] | None = None,
) -> dict[str, dict[str, object]]:
    """Run again, with ``timeout``, each mutant that ``report`` gives as a timeout.

    On a loaded machine a mutant's tests can run out of time while numba still
    compiles (nothing printed yet), which says nothing about the tests. This
    settles those verdicts; the new record keeps ``"rerun_of": "timeout"``. A
    mutant is found again in ``src`` by its file, line, operator and mutated
    line; one that is not there any more is an *error*.
    """
    with tempfile.TemporaryDirectory(prefix="formflight-mutants-") as tmp:
        for name, entry in report.items():
            records = entry["mutants"]
            assert isinstance(records, list)
            tests = entry["tests"]
            assert isinstance(tests, list)
            for rec in records:
                if rec["status"] != "timeout":
                    continue
                file, line = str(rec["where"]).rsplit(":", 1)
                path = src / file
                found = [
                    m
                    for m in (
                        mutants_of(path.read_text(encoding="utf-8"), file) if path.is_file() else []
                    )
                    if m.line == int(line)
                    and m.operator == rec["operator"]
                    and m.mutated_line == rec["mutated"]
                ]
                if len(found) != 1:
                    rec.update(status="error", tail="not found in the current sources")
                    continue
                o = run_mutant(found[0], src, tests, Path(tmp), cwd, timeout, 0)
                rec.clear()
                rec.update(_mutant_record(o), rerun_of="timeout")
                progress(f"  {o.status:<9}{o.seconds:6.0f} s  {name}: {found[0].where} (rerun)")
                entry["summary"] = summarise(records)
                entry["rerun_timeout_seconds"] = timeout
                if on_update is not None:
                    on_update(report)
    return report


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--package", action="append", choices=sorted(PACKAGES), help="repeatable; default all"
    )
    parser.add_argument(
        "--max-per-module",
        type=int,
        default=None,
        metavar="N",
        help="sample N mutants per package (default: every mutant)",
    )
    parser.add_argument("--seed", type=int, default=0, help="seed of the sample (default 0)")
    parser.add_argument("--jobs", type=int, default=1, help="mutants run at once (default 1)")
    parser.add_argument(
        "--timeout",
        type=float,
        default=None,
        help="seconds per mutant (default 3 x the baseline run + 30 s)",
    )
    parser.add_argument(
        "--no-baseline",
        action="store_true",
        help="skip the unmutated run (then --timeout, or 600 s)",
    )
    parser.add_argument(
        "--list", action="store_true", help="list the selected mutants, run nothing"
    )
    parser.add_argument(
        "--budget",
        type=float,
        default=None,
        metavar="SECONDS",
        help="start no mutant after this many seconds; the rest are reported as skipped",
    )
    parser.add_argument(
        "--rerun-timeouts",
        type=Path,
        default=None,
        metavar="REPORT",
        help="run again, with --timeout (default 1800 s), the timeouts of a report.json",
    )
    parser.add_argument("--out", type=Path, default=REPO / "mutants-report")
    args = parser.parse_args(argv)
    if args.jobs < 1 or (args.max_per_module is not None and args.max_per_module < 1):
        parser.error("--jobs and --max-per-module must be at least 1")
    src = REPO / "src"
    chosen = {n: PACKAGES[n] for n in (args.package or PACKAGES)}
    if args.list:
        for name, (patterns, _) in chosen.items():
            for m in select(src, patterns, args.max_per_module, args.seed, name):
                print(f"{name:<11} {m.where:<42} {m.operator:<8} {_first(m.mutated_line)}")
        return 0
    started = time.time()
    signal.signal(signal.SIGTERM, _interrupt)

    def write(report: dict[str, dict[str, object]], complete: bool = False) -> str:
        meta = {
            "complete": complete,
            "seed": args.seed,
            "max_per_module": args.max_per_module,
            "jobs": args.jobs,
            "budget_seconds": args.budget,
            "seconds": round(time.time() - started),
            "python": sys.version.split()[0],
            "cpus": os.cpu_count(),
            "versions": _versions(),
        }
        text = table(report)
        body = json.dumps({"meta": meta, "packages": report}, indent=2) + "\n"
        write_atomic(args.out / "report.json", body)
        write_atomic(args.out / "report.txt", text + "\n")
        return text

    if args.rerun_timeouts is not None:
        previous = json.loads(args.rerun_timeouts.read_text(encoding="utf-8"))
        report = rerun_timeouts(
            previous["packages"],
            src,
            REPO,
            args.timeout or 1800.0,
            on_update=lambda partial: write(partial),
        )
        print(write(report, complete=True))
        print(f"report: {args.out / 'report.json'}")
        return 0
    report = run_packages(
        chosen,
        src,
        REPO,
        args.max_per_module,
        args.seed,
        args.jobs,
        args.timeout,
        not args.no_baseline,
        budget=args.budget,
        on_update=lambda partial: write(partial),
    )
    print(write(report, complete=True))
    print(f"report: {args.out / 'report.json'}")
    return 0


def _interrupt(signum: int, frame: object) -> None:
    raise KeyboardInterrupt


def _first(line: str, width: int = 70) -> str:
    return line.splitlines()[0][:width] if line else ""


def _versions() -> dict[str, str]:
    from importlib.metadata import PackageNotFoundError, version

    out = {}
    for dist in ("numba", "numpy", "scipy", "pytest"):
        try:
            out[dist] = version(dist)
        except PackageNotFoundError:
            out[dist] = "none"
    return out


if __name__ == "__main__":
    sys.exit(main())
