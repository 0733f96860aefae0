"""The mutation harness ``scripts/mutants.py``: its operators and its verdicts.

Each expected mutant below is written by hand from the operator's definition
in the harness's docstring; the toy package's verdicts follow from reading
its one test (which inputs it checks and which it does not).
"""

from __future__ import annotations

import importlib.util
import sys
import textwrap
from pathlib import Path
from types import ModuleType

import pytest

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "mutants.py"


@pytest.fixture(scope="module")
def mutants() -> ModuleType:
    spec = importlib.util.spec_from_file_location("formflight_mutants_script", SCRIPT)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look the module up by name
    spec.loader.exec_module(module)
    return module


def mutated(mutants: ModuleType, source: str, operator: str) -> set[str]:
    """Every mutated source that ``operator`` makes of ``source``."""
    return {mutants.apply(source, m) for m in mutants.mutants_of(source) if m.operator == operator}


@pytest.mark.parametrize(
    ("source", "operator", "expected"),
    [
        ("y = a + b * c\n", "arith", {"y = a - b * c\n", "y = a + b / c\n"}),
        ("y = (a - b) / c\n", "arith", {"y = (a + b) / c\n", "y = (a - b) * c\n"}),
        ("y += x\ny *= x\n", "arith", {"y -= x\ny *= x\n", "y += x\ny /= x\n"}),
        # The '+' inside the comment is not the operator.
        ("y = (a  # a + here\n     + b)\n", "arith", {"y = (a  # a + here\n     - b)\n"}),
        ("ok = a < b <= c\n", "compare", {"ok = a <= b <= c\n", "ok = a < b < c\n"}),
        ("ok = a > b >= c\n", "compare", {"ok = a >= b >= c\n", "ok = a > b > c\n"}),
        ("ok = a == b\n", "compare", set()),
        ("y = -x\n", "negate", {"y = x\n"}),
        ("y = 3\n", "negate", {"y = -3\n"}),
        ("y = 0\n", "negate", set()),
        ("y = -2.5\n", "negate", {"y = 2.5\n"}),
        # A negative axis or shape index names the same axis of an array of known rank.
        ("y = a.sum(axis=1)\n", "negate", set()),
        ("y = a.shape[1]\n", "negate", set()),
        ("y = a.sum(axis=1)\n", "constant", {"y = a.sum(axis=0)\n"}),
        ("y = a[1]\n", "negate", {"y = a[-1]\n"}),
        ("y = 0\n", "constant", {"y = 1\n"}),
        ("y = 1.0\n", "constant", {"y = 0.0\n"}),
        ("y = 2.5\n", "constant", {"y = 5.0\n"}),
        ("y = -4\n", "constant", {"y = -8\n"}),
        ("ok = a and b or c\n", "boolop", {"ok = a or b or c\n", "ok = a and b and c\n"}),
        (
            "y = np.sin(t) + math.cos(t)\n",
            "trig",
            {"y = np.cos(t) + math.cos(t)\n", "y = np.sin(t) + math.sin(t)\n"},
        ),
        ("y = other.sin(t)\n", "trig", set()),
        ("def f(x):\n    return x * k\n", "return", {"def f(x):\n    return -(x * k)\n"}),
        ("def f():\n    return True\n", "return", {"def f():\n    return False\n"}),
        ("def f(a, b):\n    return a, b\n", "return", set()),
        ("def f(a, b):\n    return a < b\n", "return", set()),
    ],
)
def test_each_operator_makes_the_hand_written_mutants(
    mutants: ModuleType, source: str, operator: str, expected: set[str]
) -> None:
    assert mutated(mutants, source, operator) == expected


def test_docstrings_annotations_messages_and_all_are_not_mutated(mutants: ModuleType) -> None:
    source = textwrap.dedent(
        '''
        """Module 1 + 2."""
        __all__ = ["f"]


        def f(x: float, n: int = 1) -> float:
            """f(x) = x + 1."""
            if not x:
                raise ValueError(f"x: {x} must be more than {0 + 1}")
            return x
        '''
    )
    found = {(m.line, m.operator, m.mutated_line) for m in mutants.mutants_of(source)}
    # Only the default n = 1 (constant 0, negate -1) and `return x` are mutable.
    assert found == {
        (6, "constant", "def f(x: float, n: int = 0) -> float:"),
        (6, "negate", "def f(x: float, n: int = -1) -> float:"),
        (10, "return", "return -(x)"),
    }


def test_a_line_with_non_ascii_text_is_edited_at_the_right_place(mutants: ModuleType) -> None:
    # ast counts UTF-8 bytes in its columns; "°" is two bytes, one character.
    source = 's = "90°"; y = a + b\n'
    assert mutated(mutants, source, "arith") == {'s = "90°"; y = a - b\n'}


def test_a_mutant_names_its_file_line_and_both_versions_of_the_line(
    mutants: ModuleType,
) -> None:
    source = "a = 1\n\nb = c * d\n"
    (m,) = [m for m in mutants.mutants_of(source, "pkg/mod.py") if m.operator == "arith"]
    assert (m.where, m.original_line, m.mutated_line) == ("pkg/mod.py:3", "b = c * d", "b = c / d")


def test_the_sample_is_reproducible_and_of_the_asked_size(
    mutants: ModuleType, tmp_path: Path
) -> None:
    (tmp_path / "pkg").mkdir()
    (tmp_path / "pkg" / "m.py").write_text("".join(f"x{i} = a + {i + 2}\n" for i in range(20)))
    every = mutants.select(tmp_path, ["pkg/*.py"], None, 0, "p")
    first = mutants.select(tmp_path, ["pkg/*.py"], 7, 0, "p")
    assert len(every) == 60  # per line: arith, negate and constant on the number
    assert len(first) == 7 and set(first) <= set(every)
    assert first == mutants.select(tmp_path, ["pkg/*.py"], 7, 0, "p")
    assert first != mutants.select(tmp_path, ["pkg/*.py"], 7, 1, "p")


TOY = """
def add(a, b):
    return a + b


def is_big(x):
    return x > 10
"""

TOY_TEST = """
from toy import add, is_big


def test_add():
    assert add(2, 3) == 5


def test_big():
    assert is_big(20) and not is_big(0)
"""


def test_the_harness_kills_what_the_toy_test_checks_and_lists_what_it_misses(
    mutants: ModuleType, tmp_path: Path
) -> None:
    (tmp_path / "src" / "toy").mkdir(parents=True)
    (tmp_path / "src" / "toy" / "__init__.py").write_text(TOY)
    (tmp_path / "tests").mkdir()
    (tmp_path / "tests" / "test_toy.py").write_text(TOY_TEST)
    report = mutants.run_packages(
        {"toy": (("toy/*.py",), ("tests",))},
        tmp_path / "src",
        tmp_path,
        None,
        0,
        2,
        30.0,
        True,
        progress=lambda _: None,
    )
    verdicts = {(m["operator"], m["mutated"]): m["status"] for m in report["toy"]["mutants"]}
    # add(2, 3) == 5 tells + from - and from -(a + b); is_big(20) tells 10 from 20,
    # not is_big(0) tells 10 from -10; nothing checks x = 10, so > and >= agree.
    assert verdicts == {
        ("arith", "return a - b"): "killed",
        ("return", "return -(a + b)"): "killed",
        ("compare", "return x >= 10"): "survived",
        ("negate", "return x > -10"): "killed",
        ("constant", "return x > 20"): "killed",
    }
    assert report["toy"]["summary"] == {
        "mutants": 5,
        "killed": 4,
        "timeout": 0,
        "survived": 1,
        "error": 0,
        "skipped": 0,
        "score": 0.8,
    }


def test_a_mutant_that_hangs_the_tests_is_a_timeout_and_is_ended(
    mutants: ModuleType, tmp_path: Path
) -> None:
    (tmp_path / "src" / "loop").mkdir(parents=True)
    source = "def down(n):\n    while n > 0:\n        n -= 1\n    return n\n"
    (tmp_path / "src" / "loop" / "__init__.py").write_text(source)
    (tmp_path / "tests").mkdir()
    (tmp_path / "tests" / "test_loop.py").write_text(
        "from loop import down\n\n\ndef test_down():\n    assert down(3) == 0\n"
    )
    (hang,) = [
        m for m in mutants.mutants_of(source, "loop/__init__.py") if "n += 1" in m.mutated_line
    ]
    outcome = mutants.run_mutant(hang, tmp_path / "src", ["tests"], tmp_path, tmp_path, 3.0, 1)
    assert outcome.status == "timeout" and outcome.returncode is None
    assert outcome.seconds < 15.0
    assert mutants.summarise([outcome])["score"] == 1.0


def test_a_timeout_run_again_with_more_time_gets_its_real_verdict(
    mutants: ModuleType, tmp_path: Path
) -> None:
    # A slow test (as one that compiles on a loaded machine) that does catch the mutant.
    source = "def add(a, b):\n    return a + b\n"
    (tmp_path / "src" / "slow").mkdir(parents=True)
    (tmp_path / "src" / "slow" / "__init__.py").write_text(source)
    (tmp_path / "tests").mkdir()
    (tmp_path / "tests" / "test_slow.py").write_text(
        "import time\n\nfrom slow import add\n\n\n"
        "def test_add():\n    time.sleep(2.0)\n    assert add(2, 3) == 5\n"
    )
    (minus,) = [
        m for m in mutants.mutants_of(source, "slow/__init__.py") if "a - b" in m.mutated_line
    ]
    first = mutants.run_mutant(minus, tmp_path / "src", ["tests"], tmp_path, tmp_path, 1.0, 1)
    assert first.status == "timeout"
    report = {"slow": {"tests": ["tests"], "mutants": [mutants._mutant_record(first)]}}
    again = mutants.rerun_timeouts(
        report, tmp_path / "src", tmp_path, 60.0, progress=lambda _: None
    )
    (record,) = again["slow"]["mutants"]
    assert record["status"] == "killed" and record["rerun_of"] == "timeout"
    assert again["slow"]["summary"]["killed"] == 1 and again["slow"]["summary"]["timeout"] == 0
