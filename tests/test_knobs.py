"""The knob table (seqreach_gym/knobs.py) against the code: variables read, constants' defaults, agreeing defaults."""

import ast
import importlib
import inspect
from pathlib import Path

import pytest

from seqreach_gym.knobs import KINDS, KNOBS, knob, knobs_markdown

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("seqreach_gym", "policies", "wrappers", "benchmarks")


def _resolve(where: str):
    module, _, attribute = where.partition(":")
    value = importlib.import_module(module)
    for part in attribute.split("."):
        value = getattr(value, part)
    return value


def _variables_read() -> dict[str, list[str]]:
    """Every environment variable named by a literal in ``os.environ.get/[]`` or ``os.getenv``, by where it is read."""
    found: dict[str, list[str]] = {}
    for path in sorted(p for package in PACKAGES for p in (ROOT / package).rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            name = None
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.args:
                target = ast.unparse(node.func)
                if target in ("os.environ.get", "os.getenv", "os.environ.setdefault"):
                    name = node.args[0]
            elif isinstance(node, ast.Subscript) and ast.unparse(node.value) == "os.environ":
                name = node.slice
            if isinstance(name, ast.Constant) and isinstance(name.value, str):
                found.setdefault(name.value, []).append(f"{path.relative_to(ROOT)}:{node.lineno}")
    return found


def test_every_environment_variable_the_packages_read_is_in_the_table():
    read = _variables_read()
    documented = {k.name for k in KNOBS if k.kind == "environment"}
    system = {"DISPLAY", "WAYLAND_DISPLAY"}  # the desktop's, read to decide whether a window can open
    assert {"MENAGERIE_ROOT", "SEQREACH_PROGRESS", "SEQREACH_RESUME_EVERY_S"} <= set(read)
    missing = {name: places for name, places in read.items() if name not in documented | system}
    assert not missing, f"environment variables read but not in seqreach_gym/knobs.py: {missing}"
    assert documented <= set(read), "a documented variable the code no longer reads"


@pytest.mark.parametrize("row", KNOBS, ids=[k.name for k in KNOBS])
def test_every_row_points_at_code_that_exists_and_states_a_constants_default(row):
    assert row.kind in KINDS and row.meaning
    value = _resolve(row.where)
    if row.kind == "constant":
        assert row.where.rsplit(":", 1)[1] == row.name
        assert repr(value) == row.default, f"{row.name} is {value!r}, the table says {row.default}"
    elif row.kind == "environment":
        assert callable(value) and row.name in inspect.getsource(value), f"{row.where} does not read {row.name}"


def test_the_trainers_keyword_defaults_agree_with_agent_config_and_the_tuned_grid():
    from benchmarks.profiles import TUNED_GRID
    from policies import AgentConfig, train_recurrent_bc, tune_recurrent_bc

    config, train = AgentConfig(), inspect.signature(train_recurrent_bc).parameters
    assert train["hidden_size"].default == config.trunk_sizes[0]
    assert train["lr"].default == config.learning_rate
    assert train["epochs"].default == config.n_epochs
    tune = inspect.signature(tune_recurrent_bc).parameters
    assert tuple(tune["hidden_sizes"].default) == TUNED_GRID["hidden_sizes"]
    assert tuple(tune["lrs"].default) == TUNED_GRID["lrs"]
    assert tune["epochs"].default == TUNED_GRID["epochs"]
    assert tune["n_val_episodes"].default == TUNED_GRID["val_episodes"]


def test_docs_knobs_md_is_the_generated_table():
    regenerate = "python -m seqreach_gym.knobs > docs/knobs.md"
    assert (ROOT / "docs" / "knobs.md").read_text() == knobs_markdown(), f"run: {regenerate}"
    assert knob("ADAM_FOREACH").where == "policies.bc:ADAM_FOREACH"
    with pytest.raises(KeyError, match="known: MENAGERIE_ROOT"):
        knob("NOPE")
