"""Every deliberate error is a SeqReachError (seqreach_gym.errors): no bare ValueError or TypeError is raised."""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("seqreach_gym", "wrappers", "policies", "benchmarks")
BARE = {"ValueError", "TypeError"}


def _bare_raises(path: Path) -> list[str]:
    found = []
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Raise) and isinstance(node.exc, ast.Call) and isinstance(node.exc.func, ast.Name):
            if node.exc.func.id in BARE:
                found.append(f"{path.relative_to(ROOT)}:{node.lineno} raise {node.exc.func.id}(...)")
    return found


def test_no_module_raises_a_bare_value_or_type_error():
    found = [
        line for package in PACKAGES for path in sorted((ROOT / package).rglob("*.py")) for line in _bare_raises(path)
    ]
    assert not found, "raise a seqreach_gym.errors class (it can subclass ValueError or TypeError):\n" + "\n".join(
        found
    )


def test_the_walk_sees_a_bare_raise(tmp_path):
    sample = ROOT / "tests" / "_bare_raise_sample.py"
    try:
        sample.write_text("def f():\n    raise ValueError('x')\n")
        assert _bare_raises(sample) == ["tests/_bare_raise_sample.py:2 raise ValueError(...)"]
    finally:
        sample.unlink()


@pytest.mark.parametrize("name", ["InvalidTypeError", "CacheFormatError", "InvalidArgumentError", "CheckpointError"])
def test_the_typed_errors_keep_their_builtin_bases(name):
    from seqreach_gym import errors

    cls = getattr(errors, name)
    assert issubclass(cls, errors.SeqReachError) and issubclass(cls, (ValueError, TypeError))
