"""Score your own agent: an outside policy or learner as a row beside the paper's agents.

Two forms, one interface (``--agent-plugin SPEC --agent-name NAME``):

* **Trained under the protocol** (the fair row). ``SPEC`` is ``MODULE:FUNC`` (a
  dotted module or a ``.py`` path) naming a factory
  ``build(key, demos, seed, config) -> agent`` that the runner calls for each
  cell with exactly the demonstrations that cell's BC agents get. ``key`` is the
  cell's :class:`~seqreach_gym.keys.TaskKey` in the factory's view
  (``build.view``, default ``"NoHint"``, the reactive agent's), ``demos`` the
  expert rollouts of the cell's budget and seed as imitation ``Trajectory``
  objects in that view, ``config`` the run's :class:`~policies.config.AgentConfig`.
  For ``cross``, ``build.adapt`` (or a module-level ``adapt``)
  ``adapt(agent, target_key, target_demos, seed, config) -> agent`` receives the
  agent built on the source arm's demos; without one, the stated fallback is to
  build on the target arm's demos alone.
* **Evaluation only**: ``SPEC`` is a ready agent: ``MODULE:OBJ`` for an object
  with SB3's ``predict``, a ``.safetensors`` checkpoint of ours, or
  ``ALGO:PATH.zip`` for an SB3 model (``ALGO`` one of :func:`policies.zoo.algorithms`),
  scored on observations normalized by its ``VecNormalize`` statistics where the RL
  Zoo saves them (:func:`normalizer_file`).
  It is evaluated on the cells whose task it serves, and its row says
  "not trained under the protocol".

What a plugin may not read: the test episodes' seeds (it never receives them) and
the env's active subgoal. Evaluation hands the agent observations only, through
``predict(observation, state, episode_start, deterministic)`` on a batch of
episodes side by side, never an env; and the demonstrations' infos are stripped of
``active_index`` (the env's own progress) before the factory sees them, so a
plugin that reaches for it fails, as a typed :class:`PluginError` naming the
plugin and the cell. A plan-driven view's ``agent_pointer``, the symbolic
layer's own output, stays: the paper's deliberative agent has it too.

A plugin's cells mirror one paper agent's cells of each experiment (the same
arms, depths, seeds, budgets, sources and held-out episodes) and are keyed by
the plugin's name, view and the SHA-256 of its module's source (or its file's
bytes), so editing the plugin invalidates its cells and only its cells.
"""

from __future__ import annotations

import dataclasses
import hashlib
import importlib
import importlib.util
import inspect
import re
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.cells import Cell
from seqreach_gym.errors import PluginError
from seqreach_gym.keys import ARM_VIEWS, TaskKey

# The experiments a plugin's row joins, and the paper agent whose cells its cells mirror in each.
LAYOUT = {"within": "reactive", "cross": "reactive", "budget": "oracle"}
HIDDEN_INFO_KEYS = ("active_index",)  # the env's own progress: never handed to a plugin
FORMS = "MODULE:FUNC (a factory), MODULE:OBJ (an agent), a .safetensors checkpoint or ALGO:PATH.zip"
_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_]{0,39}$")


@dataclasses.dataclass(frozen=True)
class AgentPlugin:
    """A loaded plugin.

    Attributes:
        name: Its row's name (a cell's ``agent``).
        spec: What ``--agent-plugin`` named (a path inside the working directory is kept relative).
        digest: SHA-256 of the plugin's module source, or of its checkpoint or model file.
        view: The agent view its factory builds for (evaluation-only: the view of its task).
        trained: Whether it is trained under the protocol (a factory) or evaluation-only.
        factory, adapt: The factory and its cross-morphology hook (trained plugins).
        ready: The ready agent (evaluation-only plugins).
    """

    name: str
    spec: str
    digest: str
    view: str
    trained: bool
    factory: Callable | None = dataclasses.field(default=None, compare=False, repr=False)
    adapt: Callable | None = dataclasses.field(default=None, compare=False, repr=False)
    ready: Any = dataclasses.field(default=None, compare=False, repr=False)

    def identity(self) -> tuple[tuple[str, object], ...]:
        """What a plugin cell's ``tuning`` holds: part of its key, and how a worker loads the plugin again."""
        return (("digest", self.digest), ("plugin", self.spec), ("trained", self.trained), ("view", self.view))

    def cell_for(self, base: Cell) -> Cell:
        """This plugin's cell mirroring paper cell ``base``."""
        return dataclasses.replace(base, agent=self.name, tuning=self.identity())


def is_plugin_cell(cell: Cell | dict) -> bool:
    tuning = cell.tuning if isinstance(cell, Cell) else cell.get("tuning", {})
    return "plugin" in dict(tuning)


def _digest_file(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _portable(path: Path) -> str:
    """``path`` relative to the working directory when it lies inside it (cell keys survive a move of the checkout)."""
    path = path.resolve()
    try:
        return str(path.relative_to(Path.cwd().resolve()))
    except ValueError:
        return str(path)


_IMPORTED: dict[str, str] = {}  # dotted module -> the digest of the source it was imported from


def _import(module: str):
    """The module ``module`` names: a dotted name, or a ``.py`` path (imported under a name of its own, afresh each
    time); a dotted module whose source changed since this process imported it is reloaded."""
    if module.endswith(".py"):
        path = Path(module)
        if not path.is_file():
            raise PluginError(f"--agent-plugin: no file {module}")
        name = f"seqreach_plugin_{hashlib.sha256(str(path.resolve()).encode()).hexdigest()[:12]}"
        spec = importlib.util.spec_from_file_location(name, path)
        loaded = importlib.util.module_from_spec(spec)
        sys.modules[name] = loaded
        spec.loader.exec_module(loaded)
        return loaded
    loaded = importlib.import_module(module)
    source = inspect.getsourcefile(loaded)
    digest = _digest_file(Path(source)) if source else ""
    if _IMPORTED.setdefault(module, digest) != digest:
        loaded = importlib.reload(loaded)
        _IMPORTED[module] = digest
    return loaded


def _check_name(name: str, taken: tuple[str, ...]) -> str:
    if not isinstance(name, str) or not _NAME.match(name):
        raise PluginError(f"--agent-name must be a letter then letters, digits or _ (at most 40), got {name!r}")
    if name in taken:
        raise PluginError(f"--agent-name {name!r} is a paper agent's name; choose another (taken: {', '.join(taken)})")
    return name


def _check_view(view: object, where: str) -> str:
    if view not in ARM_VIEWS:
        raise PluginError(f"{where}.view must be one of {', '.join(ARM_VIEWS)}, got {view!r}")
    return view


def load_plugin(spec: str, name: str, taken: tuple[str, ...] = ()) -> AgentPlugin:
    """The plugin ``spec`` names (see the module docstring), as row ``name``.

    :class:`PluginError` says what is wrong; ``taken`` are the names a row may not have (the paper's agents).
    """
    if not isinstance(spec, str) or not spec:
        raise PluginError(
            f"--agent-plugin must be MODULE:FUNC, a .safetensors checkpoint or ALGO:PATH.zip, got {spec!r}"
        )
    name = _check_name(name, taken)
    if spec.endswith(".safetensors"):
        from policies import load

        path = Path(spec)
        if not path.is_file():
            raise PluginError(f"--agent-plugin: no checkpoint {spec}")
        try:
            agent = load(path)
        except Exception as exc:
            raise PluginError(f"--agent-plugin {spec}: {type(exc).__name__}: {exc}") from exc
        return AgentPlugin(name, _portable(path), _digest_file(path), agent.key.view or "NoHint", False, ready=agent)
    module, sep, attribute = spec.rpartition(":")
    if not sep or not module or not attribute:
        raise PluginError(
            f"--agent-plugin must be MODULE:FUNC, a .safetensors checkpoint or ALGO:PATH.zip, got {spec!r}"
        )
    if attribute.endswith(".zip"):
        from policies.zoo import algorithms

        algos = algorithms()
        if module not in algos:
            raise PluginError(f"--agent-plugin {spec}: the algorithm must be one of {', '.join(algos)}, got {module!r}")
        path = Path(attribute)
        if not path.is_file():
            raise PluginError(f"--agent-plugin: no SB3 model {attribute}")
        try:
            model = algos[module].load(path, device="cpu")
        except Exception as exc:
            raise PluginError(f"--agent-plugin {spec}: {type(exc).__name__}: {exc}") from exc
        view = getattr(model, "seqreach_view", None) or "NoHint"
        digest, stats = _digest_file(path), normalizer_file(path)
        if stats is not None:  # scored on the observations it was trained on; the statistics join its identity
            model = NormalizedModel(model, _load_normalizer(stats, spec))
            digest = hashlib.sha256((digest + _digest_file(stats)).encode()).hexdigest()
        return AgentPlugin(name, f"{module}:{_portable(path)}", digest, view, False, ready=model)
    try:
        loaded = _import(module)
    except PluginError:
        raise
    except Exception as exc:
        raise PluginError(f"--agent-plugin {spec}: importing {module} raised {type(exc).__name__}: {exc}") from exc
    target = getattr(loaded, attribute, None)
    if target is None:
        raise PluginError(f"--agent-plugin {spec}: {module} has no attribute {attribute!r}")
    source = Path(inspect.getsourcefile(loaded) or "")
    digest = (
        _digest_file(source) if source.is_file() else hashlib.sha256(inspect.getsource(loaded).encode()).hexdigest()
    )
    where = f"{module}:{attribute}"
    stored = f"{_portable(Path(module))}:{attribute}" if module.endswith(".py") else where
    if callable(getattr(target, "predict", None)):
        view = _check_view(getattr(target, "view", "NoHint"), where)
        return AgentPlugin(name, stored, digest, view, False, ready=target)
    if not callable(target):
        raise PluginError(f"--agent-plugin {spec}: {attribute} is neither a factory nor an agent with predict")
    view = _check_view(getattr(target, "view", "NoHint"), where)
    adapt = getattr(target, "adapt", None) or getattr(loaded, "adapt", None)
    return AgentPlugin(name, stored, digest, view, True, factory=target, adapt=adapt)


def normalizer_file(model: Path) -> Path | None:
    """The ``VecNormalize`` statistics saved with an SB3 model, where the RL Zoo puts them, or None.

    The Zoo saves ``<folder>/<env_id>.zip`` (and ``best_model.zip``) with the statistics in
    ``<folder>/<env_id>/vecnormalize.pkl``; a bare ``vecnormalize.pkl`` beside the model is read too. Two
    candidate subfolders are ambiguous and raise :class:`PluginError`.
    """
    named = model.with_suffix("") / "vecnormalize.pkl"
    if named.is_file():
        return named
    if (beside := model.parent / "vecnormalize.pkl").is_file():
        return beside
    found = sorted(model.parent.glob("*/vecnormalize.pkl"))
    if len(found) > 1:
        raise PluginError(
            f"--agent-plugin: {model} has {len(found)} candidate VecNormalize statistics "
            f"({', '.join(str(f) for f in found)}); keep the model's own beside it as vecnormalize.pkl"
        )
    return found[0] if found else None


def _load_normalizer(path: Path, spec: str) -> Any:
    """SB3's ``VecNormalize`` from its pickle (``VecNormalize.load`` without an env), frozen for evaluation."""
    import pickle

    from stable_baselines3.common.vec_env import VecNormalize

    try:
        with path.open("rb") as f:
            normalizer = pickle.load(f)  # SB3 saves these statistics as a pickle
    except Exception as exc:
        raise PluginError(f"--agent-plugin {spec}: reading {path} raised {type(exc).__name__}: {exc}") from exc
    if not isinstance(normalizer, VecNormalize):
        raise PluginError(f"--agent-plugin {spec}: {path} holds a {type(normalizer).__name__}, not a VecNormalize")
    normalizer.training, normalizer.norm_reward = False, False
    return normalizer


class NormalizedModel:
    """An SB3 model that normalizes observations with its training run's frozen ``VecNormalize`` statistics, as the
    Zoo's ``enjoy`` does; SB3's ``predict`` otherwise."""

    def __init__(self, model: Any, normalizer: Any):
        self.model, self.normalizer = model, normalizer

    def predict(
        self,
        observation: np.ndarray | dict[str, np.ndarray],
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = False,
    ) -> tuple[np.ndarray, Any]:
        observation = self.normalizer.normalize_obs(observation)
        return self.model.predict(observation, state=state, episode_start=episode_start, deterministic=deterministic)

    def __getattr__(self, name: str) -> Any:  # observation_space, policy, ... as the model has them
        if name == "model":  # not set yet (unpickling): no recursion
            raise AttributeError(name)
        return getattr(self.model, name)


_LOADED: dict[tuple, AgentPlugin] = {}


def plugin_of(cell: Cell) -> AgentPlugin:
    """The plugin a cell was made for, loaded again (once per worker and version); :class:`PluginError` if its
    source changed since the cell was made."""
    identity = dict(cell.tuning)
    memo = (identity["plugin"], cell.agent, identity["digest"])
    if memo in _LOADED:
        return _LOADED[memo]
    plugin = load_plugin(identity["plugin"], cell.agent)
    if plugin.digest == identity["digest"]:
        _LOADED[memo] = plugin
    else:
        raise PluginError(
            f"agent plugin {cell.agent!r} ({identity['plugin']}) changed since its cells were made "
            f"(source digest {plugin.digest[:12]}, cell {identity['digest'][:12]}); run the command again"
        )
    return plugin


def protocol_demos(demos: list) -> list:
    """The demonstrations as a plugin receives them: the env's own progress removed from every info."""
    out = []
    for traj in demos:
        infos = traj.infos
        if infos is not None:
            kept = np.empty(len(infos), dtype=object)  # imitation's layout: an object array of dicts
            kept[:] = [{k: v for k, v in info.items() if k not in HIDDEN_INFO_KEYS} for info in infos]
            infos = kept
        out.append(dataclasses.replace(traj, infos=infos))
    return out


def serves(plugin: AgentPlugin, key: TaskKey) -> bool:
    """Whether an evaluation-only plugin's agent can act in ``key`` (its own check, else its spaces')."""
    agent = plugin.ready
    check = getattr(agent, "check_serves", None)
    if callable(check):
        try:
            check(key)
            return True
        except Exception:
            return False
    space = getattr(agent, "observation_space", None)
    if space is None:
        return True
    from seqreach_gym.registration import make

    env = make(key)
    try:
        return getattr(space, "shape", None) == env.observation_space.shape
    finally:
        env.close()


def plugin_cells(plugin: AgentPlugin, cells: list[Cell]) -> list[Cell]:
    """The plugin's cells: each mirrors a :data:`LAYOUT` agent's cell of ``cells`` (an evaluation-only plugin:
    those whose task its agent serves)."""
    mirrored = [plugin.cell_for(c) for c in cells if LAYOUT.get(c.experiment) == c.agent]
    if plugin.trained:
        return mirrored
    return [c for c in mirrored if serves(plugin, TaskKey(c.arm, c.depth, plugin.view))]


def _call(plugin: AgentPlugin, cell: Cell, what: str, function: Callable, *args):
    try:
        agent = function(*args)
    except Exception as exc:
        raise PluginError(
            f"agent plugin {plugin.name!r} ({plugin.spec}): {what} raised {type(exc).__name__}: {exc} (cell {cell.key})"
        ) from exc
    if not callable(getattr(agent, "predict", None)):
        raise PluginError(
            f"agent plugin {plugin.name!r} ({plugin.spec}): {what} returned {type(agent).__name__}, not an agent with "
            f"SB3's predict(observation, state, episode_start, deterministic) (cell {cell.key})"
        )
    return agent


def build_plugin(runner, cell: Cell, config) -> Any:
    """A :data:`benchmarks.experiments.base.Builder` for a plugin cell: the agent, built under the protocol."""
    from benchmarks.experiments.base import Built

    plugin = plugin_of(cell)
    key = TaskKey(cell.arm, cell.depth, plugin.view)
    extra = {"plugin": {"spec": plugin.spec, "digest": plugin.digest, "trained": plugin.trained}}
    if not plugin.trained:
        return Built(plugin.ready, key, extra)
    demos = protocol_demos(runner.demos(key, cell.budget, cell.seed, cell.regime))
    if cell.source is None:
        return Built(_call(plugin, cell, "build", plugin.factory, key, demos, cell.seed, config), key, extra)
    if plugin.adapt is None:  # the stated fallback: the target's demonstrations alone
        agent = _call(
            plugin, cell, "build (no adapt: the target's demos alone)", plugin.factory, key, demos, cell.seed, config
        )
        return Built(agent, key, {**extra, "cross": "target demos only (no adapt hook)"})
    source_key = key.with_arm(cell.source)
    source_demos = protocol_demos(runner.demos(source_key, cell.budget, cell.seed, cell.regime))
    source = _call(
        plugin, cell, "build (on the source arm)", plugin.factory, source_key, source_demos, cell.seed, config
    )
    agent = _call(plugin, cell, "adapt", plugin.adapt, source, key, demos, cell.seed, config)
    return Built(agent, key, {**extra, "cross": "adapted from the source arm"})


def plugin_failure(cell: Cell, exc: Exception) -> PluginError:
    """An error of a plugin cell's evaluation (a wrong action shape, an exception in predict) as a PluginError."""
    if isinstance(exc, PluginError):
        return exc
    identity = dict(cell.tuning)
    return PluginError(
        f"agent plugin {cell.agent!r} ({identity.get('plugin')}): evaluating it raised {type(exc).__name__}: {exc} "
        f"(cell {cell.key})"
    )


__all__ = [
    "LAYOUT",
    "AgentPlugin",
    "build_plugin",
    "is_plugin_cell",
    "load_plugin",
    "plugin_cells",
    "plugin_failure",
    "plugin_of",
    "protocol_demos",
]
