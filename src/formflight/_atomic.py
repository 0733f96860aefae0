"""Writing files all or nothing: a temporary name beside the target, renamed onto it.

Every file formflight writes (result files, figures, animations, a run's
result and metrics pair, the report's folder) goes through here, so a reader
never sees half a file and a failed or interrupted write leaves the old one.
The temporary name sits in the target's folder (``os.replace`` is atomic only
within one file system), hidden, carries the process id (two processes
writing one target do not share it) and keeps the target's suffix (writers
such as matplotlib's pick the format from it).
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
from collections.abc import Iterator, Sequence
from pathlib import Path

# The signals that end a run: Ctrl-C (to the whole process group) and kill (to one pid).
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


@contextlib.contextmanager
def held_signals() -> Iterator[None]:
    """Hold SIGINT and SIGTERM in this thread for the block; one that came is raised after it.

    For a few steps that must happen together or not at all (two renames, a
    fork); threads started inside inherit the mask and keep the signals held.
    """
    if not hasattr(signal, "pthread_sigmask"):  # Windows
        yield
        return
    before = signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, before)


def temporary_name(target: Path, kind: str = "tmp") -> Path:
    """``target``'s hidden temporary name beside it: ``.stem.<pid>.<kind>.suffix``."""
    return target.with_name(f".{target.stem}.{os.getpid()}.{kind}{target.suffix}")


def discard(path: Path) -> None:
    """Remove a temporary file or folder if it is there."""
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path, ignore_errors=True)
    else:
        path.unlink(missing_ok=True)


def replace_together(moves: Sequence[tuple[Path, Path]]) -> None:
    """``os.replace(source, target)`` for each pair, in order, with the stop signals held.

    A folder replaces a folder of the same name as a whole. The signals are
    held so that an interrupt cannot land between the renames.
    """
    with held_signals():
        for source, target in moves:
            if source.is_dir() and target.is_dir() and not target.is_symlink():
                shutil.rmtree(target)
            os.replace(source, target)


@contextlib.contextmanager
def atomic_paths(*targets: str | Path) -> Iterator[tuple[Path, ...]]:
    """Temporary paths to write ``targets`` under; renamed onto them when the block succeeds.

    All the targets are replaced together (``replace_together``), so a
    result file and its metrics are both new or both old; if the block raises,
    or is interrupted, the temporary paths are removed and the targets are as
    they were.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> folder = pathlib.Path(tempfile.mkdtemp())
    >>> with atomic_paths(folder / "a.txt", folder / "b.txt") as (a, b):
    ...     _ = a.write_text("one"), b.write_text("two")
    >>> sorted(p.name for p in folder.iterdir())
    ['a.txt', 'b.txt']
    """
    finals = tuple(Path(t) for t in targets)
    temporaries = tuple(temporary_name(t) for t in finals)
    try:
        yield temporaries
        replace_together(list(zip(temporaries, finals, strict=True)))
    finally:
        for tmp in temporaries:
            discard(tmp)


@contextlib.contextmanager
def atomic_path(target: str | Path) -> Iterator[Path]:
    """A temporary path to write ``target`` under, renamed onto it when the block succeeds.

    On an error or an interrupt the temporary path is removed and ``target``
    is as it was (see ``atomic_paths``).
    """
    with atomic_paths(target) as (tmp,):
        yield tmp
