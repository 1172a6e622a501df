"""Score your own agent: an outside policy or learner as a row beside the paper's agents.

Two forms, one interface (``--agent-plugin SPEC --agent-name NAME``):

* **Trained under the protocol** (the fair row). ``SPEC`` is ``MODULE:FUNC`` (a
  dotted module or a ``.py`` path) naming a factory
  ``build(key, demos, seed, config) -> agent`` (a function, or a class whose
  instances are the agents) that the runner calls for each cell with exactly the
  demonstrations that cell's BC agents get. ``key`` is the cell's
  :class:`~seqreach_gym.keys.TaskKey` in the factory's view (``build.view``,
  default ``"NoHint"``, the reactive agent's), ``demos`` the expert rollouts of
  the cell's budget and seed as imitation ``Trajectory`` objects in that view
  (copies: changing them changes nothing else), ``config`` the run's
  :class:`~policies.config.AgentConfig`. For ``cross``, ``build.adapt`` (or a
  module-level ``adapt``) ``adapt(agent, target_key, target_demos, seed, config)
  -> agent`` receives the agent built on the source arm's demos; without one, the
  stated fallback is to build on the target arm's demos alone. Python's, NumPy's
  and torch's global random streams are seeded from the cell's seed before each
  call, so a plugin that draws from them gets the same draws in any worker and on
  resume. An agent that reports its training as ``agent.train_stats`` (a
  :class:`~policies.config.TrainStats`) has it recorded; a row without it says
  its budget is unreported.
* **Evaluation only**: ``SPEC`` is a ready agent: ``MODULE:OBJ`` for an object
  (an instance) with SB3's ``predict`` that states its view (``OBJ.view``, or a
  ``key`` with one), a ``.safetensors`` checkpoint of ours, or ``ALGO:PATH.zip``
  for an SB3 model (``ALGO`` one of :func:`policies.zoo.algorithms`). An SB3 model
  serves the task it was trained on: the env id its file or its RL Zoo folder is
  named after (``<env_id>.zip``, ``<env_id>_<n>/best_model.zip``), else
  ``--agent-env-id``; it is scored on observations normalized by the RL Zoo's
  ``<folder>/<env_id>/vecnormalize.pkl`` where there is one, or by the statistics
  ``--agent-vecnormalize`` names. It is evaluated on the cells whose task it
  serves (none is an error), and its row says "not trained under the protocol".

**A plugin is trusted code.** It runs in the benchmark's own processes with the
user's rights, so nothing here can stop a plugin that sets out to cheat; what the
runner does is hand it nothing it should not have and flag what it can see. The
protocol forbids a trained row: acting from anything but ``predict``'s
observations; running the simulator itself (its own envs reset or stepped, the
held-out episodes' seeds, :data:`~benchmarks.experiments.base.EVAL_SEED_BASE`
onwards, above all); calling the expert (``DLSExpert``, ``collect_demos``); and
reading the env's progress. The runner gives the factory and the agent no env
(the agent's answer is checked: ``(actions, state)``), strips ``active_index``
(the env's own progress) from the demonstrations' infos, and flags a row, in its
record and the leaderboard, when the plugin's source names the expert or the
seed constants, or when its code resets or steps an env or builds an expert
while the runner calls it (seen through :func:`sys.audit` events the envs and
experts raise). A plan-driven view's ``agent_pointer``, the symbolic layer's own
output, stays: the paper's deliberative agent has it too. Which views are fair
for which question: ``NoHint`` (the reactive agent's inputs) for "can memory or
architecture replace the plan", ``Hint`` (the oracle's: the active target named)
only beside the oracle row, a plan-driven view only beside the deliberative agent.

A ``.zip`` model and a ``vecnormalize.pkl`` are pickles (SB3 stores them so):
loading one runs whatever code it holds, so score only files you trust; ``--cost``
loads neither. A ``.safetensors`` checkpoint holds no code.

A plugin's cells mirror one paper agent's cells of each experiment (the same
arms, depths, seeds, budgets, sources and held-out episodes) and are keyed by
the plugin's name, view and the SHA-256 of its source (or its file's bytes):
the plugin's file and, recursively, every module of its own folder that it
imports by name (a ``.py`` plugin's folder is put on ``sys.path``, after the
suite's own packages), so editing either invalidates its cells and only its
cells. Files a plugin reads at run time are not hashed.
"""

from __future__ import annotations

import ast
import contextlib
import dataclasses
import hashlib
import importlib
import importlib.util
import inspect
import pickle
import random
import re
import sys
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.cells import Cell
from seqreach_gym.errors import PluginError, SeqReachError
from seqreach_gym.keys import ARM_VIEWS, TaskKey
from seqreach_gym.registration import make

# The experiments a plugin's row joins, and the paper agent whose cells its cells mirror in each.
LAYOUT = {"within": "reactive", "cross": "reactive", "budget": "oracle"}
HIDDEN_INFO_KEYS = ("active_index",)  # the env's own progress: never handed to a plugin
FORMS = "MODULE:FUNC (a factory), MODULE:OBJ (an agent), a .safetensors checkpoint or ALGO:PATH.zip"
_NAME = re.compile(r"[A-Za-z][A-Za-z0-9_]{0,39}")
# Names in a plugin's source that reach for the demonstrator or the held-out seeds (flagged, see the docstring).
FORBIDDEN_NAMES = {
    "DLSExpert": "the expert",
    "EXPERTS": "the expert",
    "collect_demos": "the expert's rollouts",
    "collect_indexed_demos": "the expert's rollouts",
    "expert_episodes": "the expert's rollouts",
    "EVAL_SEED_BASE": "the held-out episodes' seeds",
    "VAL_SEED_BASE": "the validation episodes' seeds",
}
FORBIDDEN_MODULES = {"policies.expert": "the expert"}


@dataclasses.dataclass(frozen=True)
class AgentPlugin:
    """A loaded plugin.

    Attributes:
        name: Its row's name (a cell's ``agent``).
        spec: What ``--agent-plugin`` named (a path inside the working directory is kept relative).
        digest: SHA-256 of the plugin's source (its file and the modules of its folder it imports), or of its
            checkpoint or model file (and statistics).
        view: The agent view its factory builds for (evaluation-only: the view of its task).
        trained: Whether it is trained under the protocol (a factory) or evaluation-only.
        task: The task an evaluation-only model or checkpoint was trained on, where known.
        flags: What its source names that the protocol forbids (see the module docstring).
        given: An SB3 model's ``env_id`` and ``vecnormalize`` where the command line gave them (part of its identity,
            so a worker loads it as the main process did).
        factory, adapt: The factory and its cross-morphology hook (trained plugins).
        ready: The ready agent (evaluation-only plugins; None when loaded without it, for ``--cost``).
    """

    name: str
    spec: str
    digest: str
    view: str | None
    trained: bool
    task: TaskKey | None = None
    flags: tuple[str, ...] = ()
    given: tuple[tuple[str, str], ...] = ()
    factory: Callable | None = dataclasses.field(default=None, compare=False, repr=False)
    adapt: Callable | None = dataclasses.field(default=None, compare=False, repr=False)
    ready: Any = dataclasses.field(default=None, compare=False, repr=False)

    def identity(self) -> tuple[tuple[str, object], ...]:
        """What a plugin cell's ``tuning`` holds: part of its key, and how a worker loads the plugin again."""
        return tuple(
            sorted(
                (("digest", self.digest), ("plugin", self.spec), ("trained", self.trained), ("view", self.view))
                + self.given
            )
        )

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


# ------------------------------------------------------------------ source: what is hashed and flagged
def _parsed(path: Path) -> ast.Module | None:
    try:
        return ast.parse(path.read_bytes(), filename=str(path))
    except (OSError, SyntaxError, ValueError):
        return None


def _module_files(root: Path, parts: list[str]) -> list[Path]:
    """The files of ``root`` that module path ``parts`` (and its parent packages) would import from."""
    found = []
    for i in range(1, len(parts) + 1):
        base = root.joinpath(*parts[:i])
        for candidate in (base.with_suffix(".py"), base / "__init__.py"):
            if candidate.is_file():
                found.append(candidate)
    return found


def local_sources(path: Path) -> list[Path]:
    """``path`` and, recursively, the modules of its own folder it imports by name (absolute or relative)."""
    root = path.resolve().parent
    seen, queue = [], [path.resolve()]
    while queue:
        current = queue.pop(0)
        if current in seen:
            continue
        seen.append(current)
        tree = _parsed(current)
        if tree is None:
            continue
        for node in ast.walk(tree):
            names: list[list[str]] = []
            if isinstance(node, ast.Import):
                names = [alias.name.split(".") for alias in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = (node.module or "").split(".") if node.module else []
                if node.level:  # relative to this file's package
                    folder = current.parent
                    for _ in range(node.level - 1):
                        folder = folder.parent
                    try:
                        prefix = list(folder.relative_to(root).parts)
                    except ValueError:
                        continue
                    base = prefix + base
                names = [base + [alias.name] for alias in node.names] or [base]
            for parts in names:
                queue += [f.resolve() for f in _module_files(root, [p for p in parts if p])]
    return seen


def source_digest(files: list[Path]) -> str:
    """The plugin file's SHA-256, combined with its helpers' when it has any (a lone file keeps its own hash)."""
    if len(files) == 1:
        return _digest_file(files[0])
    root = files[0].parent
    combined = hashlib.sha256()
    for f in files:
        combined.update(str(f.relative_to(root)).encode() + b"\0" + _digest_file(f).encode())
    return combined.hexdigest()


def source_flags(files: list[Path]) -> tuple[str, ...]:
    """What the plugin's source names that the protocol forbids a trained row (module docstring), as phrases."""
    flags = set()
    for path in files:
        tree = _parsed(path)
        if tree is None:
            continue
        for node in ast.walk(tree):
            names = []
            if isinstance(node, ast.Name):
                names = [node.id]
            elif isinstance(node, ast.Attribute):
                names = [node.attr]
            elif isinstance(node, (ast.Import, ast.ImportFrom)):
                names = [a.name.rsplit(".", 1)[-1] for a in node.names]
                modules = [a.name for a in node.names] if isinstance(node, ast.Import) else [node.module or ""]
                flags |= {f"its source imports {m} ({FORBIDDEN_MODULES[m]})" for m in modules if m in FORBIDDEN_MODULES}
            flags |= {f"its source names {n} ({FORBIDDEN_NAMES[n]})" for n in names if n in FORBIDDEN_NAMES}
    return tuple(sorted(flags))


_IMPORTED: dict[str, str] = {}  # dotted module -> the digest of the source it was imported from


def _import(module: str):
    """The module ``module`` names: a dotted name, or a ``.py`` path (imported under a name of its own, afresh each
    time, with its folder on ``sys.path`` and its own helper modules imported afresh too); a dotted module whose
    source changed since this process imported it is reloaded."""
    if module.endswith(".py"):
        path = Path(module)
        if not path.is_file():
            raise PluginError(f"--agent-plugin: no file {module}")
        folder = str(path.resolve().parent)
        if folder not in sys.path:
            sys.path.append(folder)  # after the suite's packages: a helper named like one of them cannot shadow it
        for helper in local_sources(path)[1:]:  # an edited helper is read again, not taken from sys.modules
            for name, loaded in list(sys.modules.items()):
                if getattr(loaded, "__file__", None) and Path(loaded.__file__).resolve() == helper:
                    del sys.modules[name]
        name = f"seqreach_plugin_{hashlib.sha256(str(path.resolve()).encode()).hexdigest()[:12]}"
        spec = importlib.util.spec_from_file_location(name, path)
        loaded = importlib.util.module_from_spec(spec)
        sys.modules[name] = loaded
        spec.loader.exec_module(loaded)
        return loaded
    loaded = importlib.import_module(module)
    source = _source_file(loaded, module)
    digest = _digest_file(source)
    if _IMPORTED.setdefault(module, digest) != digest:
        loaded = importlib.reload(loaded)
        _IMPORTED[module] = digest
    return loaded


def _source_file(loaded, module: str) -> Path:
    try:
        source = inspect.getsourcefile(loaded)
    except TypeError:  # a built-in module
        source = None
    if not source or not Path(source).is_file():
        raise PluginError(
            f"--agent-plugin: {module} has no Python source file to hash (a built-in or compiled module); "
            f"a plugin is a .py file or a module with its source ({FORMS})"
        )
    return Path(source)


def _check_name(name: str, taken: tuple[str, ...]) -> str:
    if not isinstance(name, str) or not _NAME.fullmatch(name):
        raise PluginError(f"--agent-name must be a letter then letters, digits or _ (at most 40), got {name!r}")
    if name in taken:
        raise PluginError(f"--agent-name {name!r} is a paper agent's name; choose another (taken: {', '.join(taken)})")
    return name


def _check_view(view: object, where: str) -> str:
    if view not in ARM_VIEWS:
        raise PluginError(f"{where}.view must be one of {', '.join(ARM_VIEWS)}, got {view!r}")
    return view


def _check_factory(target: Callable, where: str) -> None:
    """A factory must take ``(key, demos, seed, config)``: checked on its signature, before any cell runs."""
    try:
        signature = inspect.signature(target)
    except (TypeError, ValueError):
        return  # no signature to read (a builtin); the call itself will say
    try:
        signature.bind(TaskKey("panda", 1, "NoHint"), [], 0, None)
    except TypeError as exc:
        what = "a class, so a factory whose instances are the agents," if isinstance(target, type) else "a factory"
        raise PluginError(
            f"--agent-plugin {where} is {what} and must take (key, demos, seed, config), but its signature "
            f"{signature} does not ({exc}); a ready agent is an instance with predict (MODULE:OBJ)"
        ) from None


def _ready_view(target: Any, where: str) -> str:
    """The view a ready object states (``view``, or its ``key``'s); refused if it states none."""
    view = getattr(target, "view", None)
    if view is None and isinstance(getattr(target, "key", None), TaskKey):
        view = target.key.view
    if view is None:
        raise PluginError(
            f"--agent-plugin {where}: a ready agent states the view it acts in, as {where}.view = 'NoHint' (or "
            f"a key = TaskKey(arm, depth, view)); one of {', '.join(ARM_VIEWS)}"
        )
    return _check_view(view, where)


def zoo_env_id(model: Path, given: str | None = None) -> TaskKey:
    """The task an SB3 model was trained on: ``given`` (``--agent-env-id``), else the env id its file or its RL Zoo
    folder is named after; :class:`PluginError` asks for it when neither says."""
    if given is not None:
        try:
            return TaskKey.parse(given)
        except SeqReachError as exc:
            raise PluginError(f"--agent-env-id: {exc}") from None
    for name in (model.stem, re.sub(r"_\d+$", "", model.parent.name)):
        with contextlib.suppress(SeqReachError):
            return TaskKey.parse(name)
    raise PluginError(
        f"--agent-plugin: cannot tell which task {model} was trained on: neither its name nor its folder is an env "
        "id (the RL Zoo saves <log>/<algo>/<env_id>_<n>/<env_id>.zip); give it with --agent-env-id ENV_ID"
    )


def normalizer_file(model: Path, key: TaskKey, given: str | None = None) -> Path | None:
    """The ``VecNormalize`` statistics of an SB3 model: ``given`` (``--agent-vecnormalize``), else the RL Zoo's
    ``<folder>/<env_id>/vecnormalize.pkl`` beside the model, else None (no other file is guessed at)."""
    if given is not None:
        path = Path(given)
        if not path.is_file():
            raise PluginError(f"--agent-vecnormalize: no file {given}")
        return path
    zoo = model.parent / key.env_id() / "vecnormalize.pkl"
    return zoo if zoo.is_file() else None


def load_plugin(
    spec: str,
    name: str,
    taken: tuple[str, ...] = (),
    *,
    env_id: str | None = None,
    vecnormalize: str | None = None,
    unpickle: bool = True,
) -> AgentPlugin:
    """The plugin ``spec`` names (see the module docstring), as row ``name``.

    :class:`PluginError` says what is wrong; ``taken`` are the names a row may not have (the paper's agents).
    ``env_id`` and ``vecnormalize`` are an SB3 model's task and statistics where its files do not say;
    ``unpickle=False`` (``--cost``) reads an SB3 model's identity and task without loading it.
    """
    if not isinstance(spec, str) or not spec:
        raise PluginError(f"--agent-plugin must be {FORMS}, got {spec!r}")
    name = _check_name(name, taken)
    if (env_id is not None or vecnormalize is not None) and not spec.endswith(".zip"):
        raise PluginError("--agent-env-id and --agent-vecnormalize describe an SB3 model (ALGO:PATH.zip) only")
    if spec.endswith(".safetensors"):
        from policies import load  # lazy: loads torch

        path = Path(spec)
        if not path.is_file():
            raise PluginError(f"--agent-plugin: no checkpoint {spec}")
        try:
            agent = load(path)
        except Exception as exc:
            raise PluginError(f"--agent-plugin {spec}: {type(exc).__name__}: {exc}") from exc
        key = agent.key
        return AgentPlugin(name, _portable(path), _digest_file(path), key.view, False, task=key, ready=agent)
    module, sep, attribute = spec.rpartition(":")
    if not sep or not module or not attribute:
        raise PluginError(f"--agent-plugin must be {FORMS}, got {spec!r}")
    if attribute.endswith(".zip"):
        return _load_sb3(spec, name, module, Path(attribute), env_id, vecnormalize, unpickle)
    try:
        loaded = _import(module)
    except PluginError:
        raise
    except Exception as exc:
        raise PluginError(f"--agent-plugin {spec}: importing {module} raised {type(exc).__name__}: {exc}") from exc
    except SystemExit as exc:
        raise PluginError(f"--agent-plugin {spec}: importing {module} called sys.exit({exc.code!r})") from None
    target = getattr(loaded, attribute, None)
    if target is None:
        raise PluginError(f"--agent-plugin {spec}: {module} has no attribute {attribute!r}")
    files = local_sources(_source_file(loaded, module))
    digest, flags = source_digest(files), source_flags(files)
    where = f"{module}:{attribute}"
    stored = f"{_portable(Path(module))}:{attribute}" if module.endswith(".py") else where
    if not isinstance(target, type) and callable(getattr(target, "predict", None)):
        return AgentPlugin(name, stored, digest, _ready_view(target, where), False, flags=flags, ready=target)
    if not callable(target):
        raise PluginError(f"--agent-plugin {spec}: {attribute} is neither a factory nor an agent with predict")
    _check_factory(target, where)
    view = _check_view(getattr(target, "view", "NoHint"), where)
    adapt = getattr(target, "adapt", None) or getattr(loaded, "adapt", None)
    return AgentPlugin(name, stored, digest, view, True, flags=flags, factory=target, adapt=adapt)


def _load_sb3(spec, name, algo, path: Path, env_id, vecnormalize, unpickle: bool) -> AgentPlugin:
    from policies.zoo import algorithms  # lazy: loads torch

    algos = algorithms()
    if algo not in algos:
        raise PluginError(f"--agent-plugin {spec}: the algorithm must be one of {', '.join(algos)}, got {algo!r}")
    if not path.is_file():
        raise PluginError(f"--agent-plugin: no SB3 model {path}")
    key = zoo_env_id(path, env_id)
    digest, stats = _digest_file(path), normalizer_file(path, key, vecnormalize)
    if stats is not None:  # the statistics join its identity
        digest = hashlib.sha256((digest + _digest_file(stats)).encode()).hexdigest()
    stored = f"{algo}:{_portable(path)}"
    given = tuple(
        (k, v)
        for k, v in (("env_id", env_id), ("vecnormalize", vecnormalize and _portable(Path(vecnormalize))))
        if v is not None
    )
    plugin = AgentPlugin(name, stored, digest, key.view, False, task=key, given=given)
    if not unpickle:
        return plugin
    model = _load_model(algos[algo], path, key, spec)
    if stats is not None:  # scored on the observations it was trained on
        model = NormalizedModel(model, _load_normalizer(stats, spec))
    return dataclasses.replace(plugin, ready=model)


def _load_model(algo: type, path: Path, key: TaskKey, spec: str) -> Any:
    """``algo.load(path)``; a model trained with HER's replay buffer needs its env, which SB3 asks for: its task's."""
    try:
        try:
            return algo.load(path, device="cpu")
        except AssertionError as exc:
            if "HerReplayBuffer" not in str(exc):
                raise

            return algo.load(path, env=make(key), device="cpu")
    except Exception as exc:
        raise PluginError(f"--agent-plugin {spec}: {type(exc).__name__}: {exc}") from exc


def _load_normalizer(path: Path, spec: str) -> Any:
    """SB3's ``VecNormalize`` from its pickle (``VecNormalize.load`` without an env), frozen for evaluation.

    A pickle runs the code it holds: only statistics the user trusts reach here (the module docstring).
    """

    from stable_baselines3.common.vec_env import VecNormalize  # lazy: loads torch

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
    spec = identity["plugin"]
    env_id = vecnormalize = None
    if spec.endswith(".zip"):  # how the main process found its task and statistics, recorded with its cells
        env_id, vecnormalize = identity.get("env_id"), identity.get("vecnormalize")
    plugin = load_plugin(spec, cell.agent, env_id=env_id, vecnormalize=vecnormalize)
    if plugin.digest == identity["digest"]:
        _LOADED[memo] = plugin
    else:
        raise PluginError(
            f"agent plugin {cell.agent!r} ({identity['plugin']}) changed since its cells were made "
            f"(source digest {plugin.digest[:12]}, cell {identity['digest'][:12]}); run the command again"
        )
    return plugin


def protocol_demos(demos: list) -> list:
    """The demonstrations as a plugin receives them: copies (a plugin that changes them changes nothing else), with
    the env's own progress removed from every info."""
    from policies._imitation import DictObs  # lazy: loads torch

    out = []
    for traj in demos:
        infos = traj.infos
        if infos is not None:
            kept = np.empty(len(infos), dtype=object)  # imitation's layout: an object array of dicts
            kept[:] = [{k: v for k, v in info.items() if k not in HIDDEN_INFO_KEYS} for info in infos]
            infos = kept
        obs = DictObs({k: v.copy() for k, v in traj.obs.items()}) if isinstance(traj.obs, DictObs) else traj.obs.copy()
        out.append(dataclasses.replace(traj, obs=obs, acts=traj.acts.copy(), infos=infos))
    return out


def serves(plugin: AgentPlugin, key: TaskKey) -> bool:
    """Whether an evaluation-only plugin's agent can act in ``key``: an SB3 model on its own task's arm and view
    where the spaces agree (a flat view: its depth); any other by its own check, else its spaces'."""
    if plugin.task is not None and (plugin.ready is None or isinstance(plugin.ready, _SB3_TYPES())):
        if (key.arm, key.view) != (plugin.task.arm, plugin.task.view):
            return False
        return _observation_shape(plugin.task) == _observation_shape(key)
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
    return getattr(space, "shape", None) == _observation_shape(key)


def _SB3_TYPES() -> tuple[type, ...]:  # noqa: N802 (a lazy constant: SB3 loads only where a model is scored)
    from stable_baselines3.common.base_class import BaseAlgorithm  # lazy: loads torch

    return (BaseAlgorithm, NormalizedModel)


def _observation_shape(key: TaskKey):

    env = make(key)
    try:
        return getattr(env.observation_space, "shape", None)
    finally:
        env.close()


def plugin_cells(plugin: AgentPlugin, cells: list[Cell]) -> list[Cell]:
    """The plugin's cells: each mirrors a :data:`LAYOUT` agent's cell of ``cells`` (an evaluation-only plugin:
    those whose task its agent serves)."""
    mirrored = [plugin.cell_for(c) for c in cells if LAYOUT.get(c.experiment) == c.agent]
    if plugin.trained:
        return mirrored
    return [c for c in mirrored if serves(plugin, TaskKey(c.arm, c.depth, plugin.view))]


# ------------------------------------------------------------------ calling plugin code
class Audit:
    """What a plugin's code did while the runner called it, from the audit events the envs and experts raise
    (``seqreach.env.reset``, ``seqreach.env.step``, ``seqreach.expert``): resets, steps and experts built."""

    def __init__(self):
        self.resets, self.steps, self.experts = 0, 0, set()

    @contextlib.contextmanager
    def watching(self) -> Iterator[None]:
        global _WATCHED
        _install_hook()
        outer, _WATCHED = _WATCHED, self
        try:
            yield
        finally:
            _WATCHED = outer

    def findings(self) -> list[str]:
        found = []
        if self.experts:
            found.append(f"its code built the expert ({', '.join(sorted(self.experts))})")
        if self.resets or self.steps:
            found.append(f"its code ran the simulator itself ({self.resets} env resets, {self.steps} steps)")
        return found


_WATCHED: Audit | None = None
_HOOKED = False


def _hook(event: str, args: tuple) -> None:
    audit = _WATCHED
    if audit is None or not event.startswith("seqreach."):
        return
    if event == "seqreach.env.reset":
        audit.resets += 1
    elif event == "seqreach.env.step":
        audit.steps += 1
    elif event == "seqreach.expert":
        audit.experts.add(str(args[0]))


def _install_hook() -> None:
    """One audit hook a process (hooks cannot be removed); it counts only while an :class:`Audit` watches."""
    global _HOOKED
    if not _HOOKED:
        sys.addaudithook(_hook)
        _HOOKED = True


def seed_global_streams(seed: int) -> None:
    """Python's, NumPy's and torch's global random streams from ``seed``, before plugin code runs."""
    import torch  # lazy: loads torch

    random.seed(seed)
    np.random.seed(seed % 2**32)
    torch.manual_seed(seed)


def _call(plugin: AgentPlugin, cell: Cell, what: str, audit: Audit, function: Callable, *args):
    seed_global_streams(cell.seed)
    try:
        with audit.watching():
            agent = function(*args)
    except Exception as exc:
        raise PluginError(
            f"agent plugin {plugin.name!r} ({plugin.spec}): {what} raised {type(exc).__name__}: {exc} (cell {cell.key})"
        ) from exc
    except SystemExit as exc:
        raise PluginError(
            f"agent plugin {plugin.name!r} ({plugin.spec}): {what} called sys.exit({exc.code!r}) (cell {cell.key})"
        ) from None
    if isinstance(agent, type) or not callable(getattr(agent, "predict", None)):
        got = f"the class {agent.__name__}" if isinstance(agent, type) else type(agent).__name__
        raise PluginError(
            f"agent plugin {plugin.name!r} ({plugin.spec}): {what} returned {got}, not an agent (an instance) with "
            f"SB3's predict(observation, state, episode_start, deterministic) (cell {cell.key})"
        )
    return agent


class GuardedAgent:
    """A plugin's agent as evaluation sees it: ``predict`` alone, called under the cell's audit (evaluation hands it
    observations only, and checks its answer); ``check_serves`` and ``observation_space`` pass through."""

    def __init__(self, agent: Any, audit: Audit):
        self._agent, self._audit = agent, audit

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = False):
        with self._audit.watching():
            return self._agent.predict(
                observation, state=state, episode_start=episode_start, deterministic=deterministic
            )

    def __getattr__(self, name: str) -> Any:
        if name in ("check_serves", "observation_space", "train_stats"):
            return getattr(self._agent, name)
        raise AttributeError(name)


def build_plugin(runner, cell: Cell, config) -> tuple[Any, Audit]:
    """A plugin cell's agent, built under the protocol (:data:`benchmarks.experiments.base.Built`), and the audit
    that watches its calls; evaluation goes through :class:`GuardedAgent`."""
    from benchmarks.experiments.base import Built  # lazy: loads the experiment records

    plugin = plugin_of(cell)
    key = TaskKey(cell.arm, cell.depth, plugin.view)
    audit = Audit()
    extra = {"plugin": {"spec": plugin.spec, "digest": plugin.digest, "trained": plugin.trained, "view": plugin.view}}
    if not plugin.trained:
        return Built(GuardedAgent(plugin.ready, audit), key, extra), plugin, audit
    demos = protocol_demos(runner.demos(key, cell.budget, cell.seed, cell.regime))
    if cell.source is None:
        agent = _call(plugin, cell, "build", audit, plugin.factory, key, demos, cell.seed, config)
    elif plugin.adapt is None:  # the stated fallback: the target's demonstrations alone
        agent = _call(
            plugin,
            cell,
            "build (no adapt: the target's demos alone)",
            audit,
            plugin.factory,
            key,
            demos,
            cell.seed,
            config,
        )
        extra["cross"] = "target demos only (no adapt hook)"
    else:
        source_key = key.with_arm(cell.source)
        source_demos = protocol_demos(runner.demos(source_key, cell.budget, cell.seed, cell.regime))
        source = _call(
            plugin,
            cell,
            "build (on the source arm)",
            audit,
            plugin.factory,
            source_key,
            source_demos,
            cell.seed,
            config,
        )
        agent = _call(plugin, cell, "adapt", audit, plugin.adapt, source, key, demos, cell.seed, config)
        extra["cross"] = "adapted from the source arm"
    return Built(GuardedAgent(agent, audit), key, extra), plugin, audit


def run_plugin_cell(runner, cell: Cell, config, evaluate_built: Callable) -> tuple[Any, Any]:
    """Build and evaluate a plugin cell: ``(built, result)``, its record's ``plugin`` entry carrying the flags its
    source and its calls earned; any failure as a :class:`PluginError` naming the plugin and the cell."""
    built, plugin, audit = build_plugin(runner, cell, config)
    seed_global_streams(cell.seed)
    try:
        result = evaluate_built(built, cell)
    except Exception as exc:
        raise plugin_failure(cell, exc) from exc
    except SystemExit as exc:
        raise plugin_failure(cell, RuntimeError(f"predict called sys.exit({exc.code!r})")) from None
    flags = [*plugin.flags, *audit.findings()]
    if flags:
        built.extra["plugin"]["flags"] = flags
    return built, result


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
    "Audit",
    "build_plugin",
    "is_plugin_cell",
    "load_plugin",
    "local_sources",
    "plugin_cells",
    "plugin_failure",
    "plugin_of",
    "protocol_demos",
    "run_plugin_cell",
    "source_flags",
]
