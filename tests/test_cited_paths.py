"""Files and modules the docs and docstrings cite exist.

A moved or renamed module leaves its old path in prose that no import checks:
``planning/reconfigure.py`` in a docstring, ``docs/x.md`` in a comment, a link
in a markdown page. Cited here:

- in ``src/`` docstrings and comments: paths ending ``.py``, ``.md`` or
  ``.toml`` (``simulation/run.py``, ``docs/landing.md``, ``scenarios/*.toml``),
  bare page and module names (``DESIGN.md``, ``kernel.py``), and
  fully qualified names ``formflight.pkg.module[.name]``;
- in ``README.md`` and ``docs/*.md``: the same paths, and the targets of
  relative links.

A path may be relative to the repository, to ``src/`` or ``src/formflight/``,
or to the citing file's folder; a bare name (``test_lqr.py``) may be anywhere in
``src/``, ``tests/``, ``scripts/``, ``docs/`` or at the top; a glob
(``control/*.py``) must match a file. A
qualified name must be a module, or a name a module defines or imports.
"""

from __future__ import annotations

import ast
import io
import re
import tokenize
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src"
PACKAGE = SRC / "formflight"

# A path with a folder, or a bare page or module name (a bare .toml is the user's own file,
# as in ``formflight show step-response > my.toml``).
PATH = re.compile(
    r"(?<![\w./-])(?:(?:[\w*.-]+/)+[\w*-]+(?:\.[\w*-]+)*\.(?:py|md|toml)"
    r"|[\w*-]+(?:\.[\w*-]+)*\.(?:py|md))\b"
)
QUALIFIED = re.compile(r"\bformflight(?:\.[A-Za-z_]\w*)+")
LINK = re.compile(r"\]\(([^)#\s]+)(?:#[^)]*)?\)")
# Placeholders, not citations: the resolver of dotted names in _cache explains itself
# with a made-up module.
EXAMPLES = {"formflight.a", "formflight.a.b"}


def prose_of_source(path: Path) -> str:
    """The docstrings and comments of a Python file, one per line."""
    text = path.read_text(encoding="utf-8")
    parts = [
        tok.string
        for tok in tokenize.generate_tokens(io.StringIO(text).readline)
        if tok.type == tokenize.COMMENT
    ]
    for node in ast.walk(ast.parse(text)):
        if isinstance(node, ast.Module | ast.ClassDef | ast.FunctionDef | ast.AsyncFunctionDef):
            doc = ast.get_docstring(node, clean=False)
            if doc:
                parts.append(doc)
    return "\n".join(parts)


def path_exists(cited: str, near: Path) -> bool:
    if "/" not in cited:  # a bare name is shorthand for a file anywhere in the repository
        return any(
            any((ROOT / top).rglob(cited)) for top in ("src", "tests", "scripts", "docs")
        ) or any(ROOT.glob(cited))
    for base in (ROOT, SRC, PACKAGE, near):
        if "*" in cited:
            if any(base.glob(cited)):
                return True
        elif (base / cited).is_file():
            return True
    return False


def module_file(parts: list[str]) -> Path | None:
    base = SRC.joinpath(*parts)
    for candidate in (base.with_suffix(".py"), base / "__init__.py"):
        if candidate.is_file():
            return candidate
    return None


def defines(module: Path, name: str) -> bool:
    """Whether ``name`` is bound at the top level of a module (def, class, assignment, import)."""
    for node in ast.parse(module.read_text(encoding="utf-8")).body:
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
            if node.name == name:
                return True
        elif isinstance(node, ast.Assign | ast.AnnAssign):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            if any(isinstance(t, ast.Name) and t.id == name for t in targets):
                return True
        elif isinstance(node, ast.Import | ast.ImportFrom):
            if any((a.asname or a.name.split(".")[0]) == name for a in node.names):
                return True
        elif isinstance(node, ast.If):  # TYPE_CHECKING imports and the like
            nested = ast.Module(body=node.body + node.orelse, type_ignores=[])
            if name in {
                a.asname or a.name
                for n in ast.walk(nested)
                if isinstance(n, ast.Import | ast.ImportFrom)
                for a in n.names
            }:
                return True
    # A lazy front door names its public objects in __all__.
    return bool(re.search(rf"__all__[^\]]*['\"]{re.escape(name)}['\"]", module.read_text()))


def qualified_exists(name: str) -> bool:
    """``formflight.a.b.c``: a module, or a module's top-level name, or a class's attribute."""
    parts = name.split(".")
    for cut in range(len(parts), 0, -1):
        module = module_file(parts[:cut])
        if module is None:
            continue
        rest = parts[cut:]
        return not rest or defines(module, rest[0])
    return False


def cited(prose: str, near: Path, links: bool) -> list[str]:
    missing = [p for p in PATH.findall(prose) if not path_exists(p, near)]
    missing += [n for n in set(QUALIFIED.findall(prose)) - EXAMPLES if not qualified_exists(n)]
    if links:
        missing += [
            t
            for t in LINK.findall(prose)
            if "://" not in t and not t.startswith("mailto:") and not (near / t).exists()
        ]
    return sorted(set(missing))


SOURCES = sorted(PACKAGE.rglob("*.py"))
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: str(p.relative_to(SRC)))
def test_docstrings_and_comments_cite_files_that_exist(path: Path) -> None:
    assert cited(prose_of_source(path), path.parent, links=False) == []


@pytest.mark.parametrize("path", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_docs_cite_files_that_exist(path: Path) -> None:
    assert cited(path.read_text(encoding="utf-8"), path.parent, links=True) == []


def test_the_scan_finds_a_missing_file_a_missing_module_and_a_dead_link() -> None:
    prose = (
        "see simulation/nothing.py, docs/nowhere.md, formflight.io.nothing, "
        "formflight.io.results.nothing, [x](nowhere.md); but simulation/run.py? "
    )
    found = cited(prose, ROOT / "docs", links=True)
    assert "simulation/nothing.py" in found
    assert "docs/nowhere.md" in found
    assert "formflight.io.nothing" in found
    assert "formflight.io.results.nothing" in found
    assert "nowhere.md" in found
    assert not {"formflight.io.results", "formflight.io.results.save", "docs/control.md"} & set(
        cited("formflight.io.results formflight.io.results.save docs/control.md", ROOT, False)
    )
