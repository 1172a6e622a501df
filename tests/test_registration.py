import ast
import json
import os
import re
import subprocess
import sys
import warnings
from pathlib import Path

import gymnasium as gym
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env
from sweep import sweep

import seqreach_gym
from seqreach_gym import (
    ARMS,
    MAX_DEPTH,
    REGISTERED_DEPTHS,
    VIEW_NAMES,
    TaskKey,
    base_env_ids,
    compat,
    env_id,
    generic_env_ids,
)
from seqreach_gym.errors import (
    InvalidDepthError,
    RegisteredDepthError,
    SeqReachError,
    UnknownArmError,
    UnknownEnvIdError,
    UnknownWrapperError,
)

ROOT = Path(__file__).resolve().parents[1]
LAYERS = ("seqreach_gym", "wrappers", "policies", "benchmarks")  # each may import only those before it


def test_registered_ids_are_arms_times_depths():
    registered = {i for i in gym.registry if i.startswith("SeqReach-") and "-K" in i and i.count("-") == 3}
    expected = {f"SeqReach-{arm}-K{k}-v0" for arm in ARMS for k in (1, 2, 3, 4)}
    assert registered == expected == set(base_env_ids())
    assert REGISTERED_DEPTHS == (1, 2, 3, 4)


def test_register_again_is_silent():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        seqreach_gym.register_envs()


@pytest.mark.parametrize("name", sweep(base_env_ids()))
def test_env_checkers_pass(name):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        env = gym.make(name)
        gym_check_env(env.unwrapped, skip_render_check=True)
        sb3_check_env(env.unwrapped, warn=True)
        env.close()


def test_time_limit_is_registered_as_90_steps_per_subgoal():
    for name in base_env_ids():
        key = TaskKey.parse(name)
        assert gym.spec(name).max_episode_steps == 90 * key.depth
        assert gym.spec(key.with_view("NoHint").env_id()).max_episode_steps == 90 * key.depth


def test_generic_ids_take_any_depth():
    from seqreach_gym.keys import TASKS

    expected = sum(len(f.bodies) * (1 + len(f.views)) for f in TASKS.values() if f.fixed_depth is None)
    assert len(generic_env_ids()) == expected and "Goto-go2-BaseFrame-v0" in generic_env_ids()
    env = gym.make("SeqReach-panda-v0", depth=6)
    obs, _ = env.reset(seed=0)
    assert obs["targets"].shape == (18,) and env.unwrapped.max_episode_steps == 540
    env = gym.make("SeqReach-kinova_gen3-NoHint-v0", depth=5)
    assert env.reset(seed=0)[0].shape == (2 * 7 + 3 + 15,)


def test_a_registered_depth_cannot_be_overridden():
    with pytest.raises(RegisteredDepthError, match=r"SeqReach-panda-v0', depth=6"):
        gym.make(env_id("panda", 1), depth=6)
    with pytest.raises(RegisteredDepthError, match="registered for K=2"):
        gym.make(env_id("panda", 2, "Hint"), depth=3)


def test_keys_reach_any_depth_through_make():
    key = TaskKey("ur10e", 7, "AgentPointer")
    env = seqreach_gym.make(key)
    assert env.spec.id == key.env_id() == "SeqReach-ur10e-K7-AgentPointer-v0"
    assert env.spec.max_episode_steps == 630 and env.unwrapped.depth == 7
    assert TaskKey.parse(key.env_id()) == key
    assert TaskKey.coerce(key.env_id()) is not key and TaskKey.coerce(key) is key


@pytest.mark.parametrize(
    "bad, error, message",
    [
        ("SeqReach-pandaa-K3-v0", UnknownArmError, "known arms: panda, kinova_gen3"),
        ("SeqReach-panda-K3-Pointer-v0", UnknownWrapperError, "known wrappers: Hint, NoHint, AgentPointer"),
        ("SeqReach-panda-K0-v0", InvalidDepthError, f"<= {MAX_DEPTH}"),
        ("SeqReach-panda-K65-NoHint-v0", InvalidDepthError, "got 65"),
        ("CartPole-v1", UnknownEnvIdError, r"SeqReach-<arm>-K<depth>\[-<view>\]-v0"),
        ("SeqReach-panda-v0", UnknownEnvIdError, "view one of Hint, NoHint"),
        (None, UnknownEnvIdError, "not a SeqReach env id"),
    ],
)
def test_unknown_ids_raise_typed_errors_naming_the_accepted_values(bad, error, message):
    with pytest.raises(error, match=message) as info:
        TaskKey.parse(bad)
    assert isinstance(info.value, SeqReachError)


def test_keys_validate_their_fields():
    with pytest.raises(UnknownArmError):
        TaskKey("ur11", 1)
    with pytest.raises(InvalidDepthError):
        TaskKey("panda", 2.0)
    with pytest.raises(UnknownWrapperError):
        TaskKey("panda", 1, "hint")
    assert TaskKey("panda", 3, "NoHint").bare == TaskKey("panda", 3)


def test_view_name_list_equals_the_wrapper_table():
    from wrappers.table import WRAPPER_SPECS

    assert VIEW_NAMES == tuple(WRAPPER_SPECS)


def _run(code: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=os.environ, timeout=120)


@pytest.mark.parametrize("prefix", ["", "seqreach_gym:"])
def test_gym_make_in_a_fresh_process_finds_ids_and_imports_nothing_above_the_task(prefix):
    """On gymnasium 0.29 ``import gymnasium`` registers the ids (its plugin hook); on 1.x, which has none, the
    ``seqreach_gym:`` prefix does (as it does on 0.29), and a bare id is gymnasium's own NameNotFound."""
    name = prefix + env_id("panda", 3)
    if compat.GYMNASIUM_1 and not prefix:
        result = _run(
            f"import gymnasium as gym\ntry:\n    gym.make({name!r})\nexcept gym.error.NameNotFound:\n    print('ok')"
        )
        assert result.returncode == 0 and result.stdout.strip() == "ok", result.stderr
        return
    code = (
        "import sys, warnings; warnings.simplefilter('error');"
        "import gymnasium as gym;"
        f"env = gym.make({name!r}); obs, info = env.reset(seed=0);"
        "assert not {'wrappers', 'policies', 'benchmarks'} & set(sys.modules), sorted(sys.modules);"
        "assert env.unwrapped.depth == 3; print('ok')"
    )
    result = _run(code)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip().endswith("ok")


def test_plain_gymnasium_import_loads_no_env_module():
    """What the plugin hook (0.29) runs in every process that imports gymnasium: the arm table, keys and
    registration, never the env modules (on 1.x, importing gymnasium runs nothing of ours at all)."""
    result = _run(
        "import json, sys, gymnasium; print(json.dumps([m for m in sys.modules if m.split('.')[0] in "
        "('seqreach_gym', 'wrappers', 'policies', 'benchmarks')]))"
    )
    assert result.returncode == 0, result.stderr
    loaded = set(json.loads(result.stdout))
    assert "seqreach_gym.env" not in loaded and not {"wrappers", "policies", "benchmarks"} & loaded
    assert ("seqreach_gym.registration" in loaded) == compat.PLUGIN_HOOK


def test_import_gymnasium_beside_a_users_own_wrappers_and_policies(tmp_path):
    (tmp_path / "wrappers.py").write_text("raise RuntimeError('the user\\'s own wrappers.py was imported')\n")
    (tmp_path / "policies.py").write_text("raise RuntimeError('the user\\'s own policies.py was imported')\n")
    first = "" if compat.PLUGIN_HOOK else "import seqreach_gym\n"  # 1.x: as its env packages ask
    (tmp_path / "script.py").write_text(
        f"import gymnasium as gym\n{first}env = gym.make({env_id('sawyer', 2)!r})\nenv.reset(seed=0)\nprint('ok')\n"
    )
    result = subprocess.run(
        [sys.executable, "script.py"], capture_output=True, text=True, cwd=tmp_path, env=os.environ, timeout=120
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip().endswith("ok")


def _imported_layers(path: Path) -> set[str]:
    """Our top-level packages that ``path`` imports anywhere, functions included."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        names = [a.name for a in node.names] if isinstance(node, ast.Import) else []
        if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names = [node.module]
        found |= {n.split(".")[0] for n in names} & set(LAYERS)
    return found


@pytest.mark.parametrize("layer", LAYERS)
def test_imports_run_one_way(layer):
    """task <- wrappers <- policies <- benchmarks: no module imports a package above its own, even in a function."""
    above = set(LAYERS[LAYERS.index(layer) + 1 :])
    offenders = {
        str(path.relative_to(ROOT)): sorted(_imported_layers(path) & above) for path in (ROOT / layer).rglob("*.py")
    }
    assert {p: up for p, up in offenders.items() if up} == {}


def _runtime_nodes(tree: ast.AST):
    """Every node Python may run on import or call: all but ``if TYPE_CHECKING:`` bodies (typing only) and ``if
    __name__ == "__main__":`` bodies (a script's entry, which runs as another module, ``__main__``)."""

    def skipped(node: ast.AST) -> bool:
        test = node.test if isinstance(node, ast.If) else None
        return (
            isinstance(test, ast.Name)
            and test.id == "TYPE_CHECKING"
            or isinstance(test, ast.Attribute)
            and test.attr == "TYPE_CHECKING"
            or isinstance(test, ast.Compare)
            and isinstance(test.left, ast.Name)
            and test.left.id == "__name__"
        )

    stack = [tree]
    while stack:
        node = stack.pop()
        yield node
        for child in ast.iter_child_nodes(node):
            stack.extend(child.orelse if skipped(child) else [child])


def _module_graph(package: str) -> dict[str, dict[str, int]]:
    """``module -> {module of the same package it imports: line}``, imports in functions included. ``from pkg import
    name`` is the submodule ``pkg.name`` where there is one, else what the package's lazy table (``_LAZY``) loads the
    name from, else the package itself."""
    files = {}
    for path in (ROOT / package).rglob("*.py"):
        parts = path.relative_to(ROOT).with_suffix("").parts
        files[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    lazy = {}
    for module, path in files.items():
        if path.name == "__init__.py":
            for node in ast.parse(path.read_text()).body:
                if isinstance(node, ast.Assign) and getattr(node.targets[0], "id", None) == "_LAZY":
                    lazy[module] = ast.literal_eval(node.value)
    graph = {module: {} for module in files}
    for module, path in files.items():
        for node in _runtime_nodes(ast.parse(path.read_text())):
            found = []
            if isinstance(node, ast.Import):
                for alias in node.names:
                    name = alias.name
                    while name and name not in files:
                        name = name.rpartition(".")[0]
                    found += [name] if name else []
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module in files:
                for alias in node.names:
                    sub = f"{node.module}.{alias.name}"
                    found.append(sub if sub in files else lazy.get(node.module, {}).get(alias.name, node.module))
            for target in found:
                if target != module and target in files:
                    graph[module].setdefault(target, node.lineno)
    return graph


def _circles(graph: dict[str, dict[str, int]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan's algorithm)."""
    index, low, stack, on_stack, circles = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while not component or component[-1] != v:
                component.append(stack.pop())
                on_stack.discard(component[-1])
            if len(component) > 1:
                circles.append(sorted(component))

    for v in graph:
        if v not in index:
            visit(v)
    return circles


@pytest.mark.parametrize("layer", LAYERS)
def test_no_import_circles_inside_a_package(layer):
    """Within each package, no module imports (even in a function) one that imports it back, directly or not."""
    graph = _module_graph(layer)
    circles = _circles(graph)
    shown = {
        " <-> ".join(c): [f"{a} -> {b} (line {graph[a][b]})" for a in c for b in graph[a] if b in c] for c in circles
    }
    assert shown == {}


def _with_comment_above(lines: list[str], lineno: int) -> str:
    """Line ``lineno`` (1-based) with the comment lines right above it, which may carry its reason."""
    start = lineno - 1
    while start > 0 and lines[start - 1].lstrip().startswith("#"):
        start -= 1
    return "\n".join(lines[start:lineno])


def _function_level_imports(path: Path) -> list[tuple[int, str, set[str]]]:
    """``(line, first line's text, modules)`` of every import inside a function of the file at ``path``."""
    source = path.read_text()
    lines = source.splitlines()
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            for sub in ast.walk(node):
                if isinstance(sub, ast.Import):
                    found.append((sub.lineno, _with_comment_above(lines, sub.lineno), {a.name for a in sub.names}))
                elif isinstance(sub, ast.ImportFrom):
                    module = "." * sub.level + (sub.module or "")
                    found.append((sub.lineno, _with_comment_above(lines, sub.lineno), {module}))
    return sorted(set((line, text, frozenset(modules)) for line, text, modules in found))


def _top_level_modules(path: Path) -> set[str]:
    """The modules the file at ``path`` imports at module level (``TYPE_CHECKING`` blocks left out)."""
    modules, stack = set(), list(ast.parse(path.read_text()).body)
    while stack:
        node = stack.pop()
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            continue
        if isinstance(node, (ast.If, ast.Try, ast.With)):
            stack.extend(n for block in ("body", "orelse", "finalbody", "handlers") for n in getattr(node, block, []))
        elif isinstance(node, ast.ExceptHandler):
            stack.extend(node.body)
        elif isinstance(node, ast.Import):
            modules |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            modules.add("." * node.level + (node.module or ""))
    return modules


@pytest.mark.parametrize("layer", LAYERS)
def test_function_level_imports_say_why(layer):
    """STYLE 20: imports sit at the top of the file; one inside a function only where it buys start-up time, its
    first line (or a comment right above it) saying so (``# lazy: loads torch``), and never of a module the file
    imports at its top anyway."""
    unexplained, pointless = [], []
    for path in sorted((ROOT / layer).rglob("*.py")):
        top = _top_level_modules(path)
        for line, text, modules in _function_level_imports(path):
            where = f"{path.relative_to(ROOT)}:{line}"
            if not re.search(r"# lazy: \S", text):
                unexplained.append(where)
            if modules & top:
                pointless.append(f"{where} ({', '.join(sorted(modules & top))})")
    assert unexplained == [] and pointless == []


def test_the_lazy_import_check_finds_an_unexplained_one(tmp_path):
    """The check itself: an unmarked import in a function and one the file makes at its top anyway are found."""
    module = tmp_path / "m.py"
    module.write_text(
        "import json\n\ndef f():\n    import json  # lazy: loads json\n    import torch\n    # lazy: loads sklearn\n"
        "    import sklearn\n    return json, torch, sklearn\n"
    )
    imports = _function_level_imports(module)
    assert [(line, set(modules)) for line, _, modules in imports] == [(4, {"json"}), (5, {"torch"}), (7, {"sklearn"})]
    assert [bool(re.search(r"# lazy: \S", text)) for _, text, _ in imports] == [True, False, True]
    assert _top_level_modules(module) == {"json"}


def test_the_circle_check_finds_a_circle(tmp_path, monkeypatch):
    """The check itself: two modules importing each other, one in a function, are a circle."""
    package = tmp_path / "pkg"
    package.mkdir()
    (package / "__init__.py").write_text("")
    (package / "a.py").write_text("from pkg.b import g\n\ndef f():\n    return g()\n")
    (package / "b.py").write_text("def g():\n    from pkg import a\n    return a\n")
    (package / "c.py").write_text("from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from pkg import a\n")
    monkeypatch.setattr(sys.modules[__name__], "ROOT", tmp_path)
    assert _circles(_module_graph("pkg")) == [["pkg.a", "pkg.b"]]
