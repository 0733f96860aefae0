"""Where numba caches formflight's compiled functions: a folder keyed by the sources.

numba checks a cached function only against the file that defines it, yet
the compiled loop inlines functions and reads constants from other modules
(``dynamics.model``, ``dynamics.mixer``, ``control.lqr``, ``_jit`` ...). An
edit to one of those, or a ``git pull`` into an editable install, would
leave the old machine code in use. So formflight's cache lives in a folder
named by a hash of every source the compiled code can depend on (each
module that imports numba and, transitively, every formflight module those
import), the package's place and the Python, numba and numpy versions: any
change to those picks a new, empty folder and everything compiles afresh.

The folder is ``formflight-<key>`` inside the user's ``NUMBA_CACHE_DIR``
when one is set, else inside the package's ``__pycache__``, else (a package
directory that cannot be written) inside ``$XDG_CACHE_HOME/formflight``
(``~/.cache/formflight``). It must be chosen before numba decorates any
function (numba fixes a function's cache path then), so ``formflight``'s
``__init__`` calls ``use_keyed_cache`` first; it does not import numba.
"""

from __future__ import annotations

import hashlib
import os
import re
import sys
from collections.abc import Mapping
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

PACKAGE_DIR = Path(__file__).resolve().parent
PREFIX = "formflight-"
# A keyed folder's name: the prefix and 16 hex digits of the key.
_KEYED = re.compile(re.escape(PREFIX) + "[0-9a-f]{16}")
# Keyed folders kept in one place (this one and the most recently used others):
# a few edits back, or a few checkouts sharing one NUMBA_CACHE_DIR.
KEEP = 4


def _version(dist: str) -> str:
    try:
        return version(dist)
    except PackageNotFoundError:
        return "none"


# A module with compiled code imports numba at its top; what it reads at
# compile time are the formflight modules it (and they) import.
_USES_NUMBA = re.compile(r"^(?:import numba|from numba)\b", re.MULTILINE)
_IMPORTS = re.compile(
    r"^[ \t]*(?:from[ \t]+(formflight(?:\.\w+)*)[ \t]+import[ \t]+([\w, \t()]+)"
    r"|import[ \t]+(formflight(?:\.\w+)*))",
    re.MULTILINE,
)


def _module_file(package_dir: Path, module: str) -> Path | None:
    """The file of ``formflight.a.b`` under ``package_dir``, if there is one."""
    parts = module.split(".")[1:]
    base = package_dir.joinpath(*parts)
    for candidate in (base.with_suffix(".py"), base / "__init__.py"):
        if parts and candidate.is_file():
            return candidate
    return None


def compiled_sources(package_dir: Path = PACKAGE_DIR) -> list[Path]:
    """The sources compiled code can depend on, sorted: every module that imports
    numba, and every formflight module those import, transitively.

    Imports are read as text, at any indentation (inside functions too), so
    the set is never smaller than what the compiled code reads. Each parent
    package's ``__init__`` counts too, since importing a module runs it.
    """
    files: list[Path] = []
    for folder, dirs, names in os.walk(package_dir):
        # The caches themselves live in __pycache__ (and hold no sources).
        dirs[:] = [d for d in dirs if d != "__pycache__" and not d.startswith(".")]
        files.extend(Path(folder, n) for n in names if n.endswith(".py"))
    texts = {path: path.read_text(encoding="utf-8") for path in files}
    todo = [path for path, text in texts.items() if _USES_NUMBA.search(text)]
    seen = set(todo)
    while todo:
        path = todo.pop()
        found: list[Path | None] = []
        rel = path.relative_to(package_dir).parts
        for depth in range(1, len(rel)):  # parent packages' __init__
            found.append(package_dir.joinpath(*rel[:depth], "__init__.py"))
        for match in _IMPORTS.finditer(texts.get(path, "")):
            module: str = match.group(1) or match.group(3)
            imported: str = match.group(2) or ""
            found.append(_module_file(package_dir, module))
            # from formflight.a import b: b may be a module of its own.
            for name in imported.replace("(", " ").replace(")", " ").split(","):
                if name.strip():
                    found.append(_module_file(package_dir, f"{module}.{name.split()[0]}"))
        for dep in found:
            if dep is not None and dep.is_file() and dep not in seen:
                seen.add(dep)
                todo.append(dep)
    return sorted(seen)


def source_key(package_dir: Path = PACKAGE_DIR) -> str:
    """16 hex digits of SHA-256 over the compiled code's sources, the package's path and versions.

    The files are ``compiled_sources``, in sorted order, each as its path
    relative to ``package_dir`` and its bytes, so an edit to any of them, or
    a module they start to import, changes the key; an edit to a module no
    compiled code reaches (the command line, plots) keeps the cache.
    """
    h = hashlib.sha256()
    for part in (
        str(package_dir),
        sys.version,
        _version("numba"),
        _version("numpy"),
    ):
        h.update(part.encode())
        h.update(b"\0")
    for path in compiled_sources(package_dir):
        data = path.read_bytes()
        h.update(path.relative_to(package_dir).as_posix().encode())
        h.update(b"\0%d\0" % len(data))
        h.update(data)
    return h.hexdigest()[:16]


def cache_root(environ: Mapping[str, str], package_dir: Path = PACKAGE_DIR) -> Path:
    """The folder that holds the keyed folders (see the module docstring).

    A ``NUMBA_CACHE_DIR`` that is itself a keyed folder was set by a parent
    formflight process, so its parent folder is the root the user chose.
    """
    user = environ.get("NUMBA_CACHE_DIR", "")
    if user:
        path = Path(os.path.abspath(user))  # the same folder for children in other folders
        return path.parent if _KEYED.fullmatch(path.name) else path
    pycache = package_dir / "__pycache__"
    if os.access(pycache if pycache.is_dir() else package_dir, os.W_OK):
        return pycache
    xdg = environ.get("XDG_CACHE_HOME", "")
    base = Path(xdg) if xdg and os.path.isabs(xdg) else Path.home() / ".cache"
    return base / "formflight"


def prune(root: Path, current: Path, keep: int = KEEP) -> None:
    """Remove keyed folders in ``root`` beyond the ``keep`` most recently used ones.

    ``current`` is marked used now. Folders of other names are left alone;
    errors (a folder another process removes first) are ignored.
    """
    try:
        if current.is_dir():
            os.utime(current)
        others = [p for p in os.scandir(root) if p.is_dir() and _KEYED.fullmatch(p.name)]
    except OSError:
        return
    others = [p for p in others if p.name != current.name]
    if len(others) < keep:
        return
    import shutil

    def used(entry: os.DirEntry[str]) -> float:
        try:
            return entry.stat().st_mtime
        except OSError:
            return 0.0

    others.sort(key=used, reverse=True)
    for entry in others[keep - 1 :]:
        shutil.rmtree(entry.path, ignore_errors=True)


def keyed_folder(environ: Mapping[str, str], package_dir: Path = PACKAGE_DIR) -> Path:
    """The folder for the current sources: ``formflight-<key>`` in ``cache_root``."""
    return cache_root(environ, package_dir) / (PREFIX + source_key(package_dir))


def use_keyed_cache() -> Path:
    """Point numba's cache at the folder keyed by the current sources; return it.

    Sets ``NUMBA_CACHE_DIR`` (child processes, such as the comparison
    workers, find the same folder) and, where numba is already imported,
    ``numba.config.CACHE_DIR``, which numba reads when it decorates a
    function. Old keyed folders beside it are pruned (see ``prune``).
    """
    folder = keyed_folder(os.environ)
    os.environ["NUMBA_CACHE_DIR"] = str(folder)
    config = sys.modules.get("numba.core.config")
    if config is not None:
        config.CACHE_DIR = str(folder)  # type: ignore[attr-defined]
    prune(folder.parent, folder)
    return folder
