"""How big a benchmark run is: the :class:`Profile` dataclass, its named presets, and its CLI flags.

Every flag of ``benchmarks/run.py`` that changes the run is derived from a
field of :class:`Profile` (its metadata says the flag, how to parse it and its
help), so the flags and the profile cannot drift apart. A profile is
validated as a whole before any work starts; every problem is one line.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from policies.config import MAX_WIDTH, AgentConfig
from seqreach_gym.arms import ARMS, SOURCE_ARMS
from seqreach_gym.errors import InvalidArgumentError, SeqReachError
from seqreach_gym.keys import MAX_DEPTH, TARGET_SAMPLINGS

DEPTHS = (1, 2, 3, 4)
BUDGETS = (3, 10, 30, 100, 300, 1000)
# The tuned GRU's grid (issue 32 item 3). It contains the matched GRU's configuration: hidden 256 (the trunk
# width), lr 1e-3 and, because a checkpoint is scored every 20 epochs up to 300, its 300 epochs, so tuning can
# never choose worse than matched on validation. Checkpoints are scored on 60 validation episodes (the test
# cells' count), where 20 had left a choice among close candidates to a few episodes.
TUNED_GRID = {"hidden_sizes": (128, 256, 512), "lrs": (1e-3, 3e-4), "epochs": 300, "val_episodes": 60}


class ProfileError(SeqReachError, ValueError):
    """A benchmark profile (or its flags) that cannot run; one line per problem."""

    def __init__(self, problems: list[str]):
        self.problems = list(problems)
        super().__init__("\n".join(self.problems))


def _csv(cast: Callable[[str], Any]) -> Callable[[str], tuple]:
    def parse(text: str) -> tuple:
        return tuple(cast(part.strip()) for part in text.split(",") if part.strip())

    return parse


def _grid(text: str) -> tuple:
    """``HIDDEN,..:LR,..:EPOCHS[:VAL_EPISODES]`` as the tuned grid's sorted items (validation episodes default 60)."""
    parts = text.split(":")
    if len(parts) not in (3, 4):
        raise InvalidArgumentError(f"expected HIDDEN,..:LR,..:EPOCHS[:VAL_EPISODES], got {text!r}")
    grid = {
        "hidden_sizes": tuple(int(h) for h in parts[0].split(",")),
        "lrs": tuple(float(x) for x in parts[1].split(",")),
        "epochs": int(parts[2]),
        "val_episodes": int(parts[3]) if len(parts) == 4 else TUNED_GRID["val_episodes"],
    }
    return tuple(sorted(grid.items()))


def _flag(name: str, parse: Callable[[str], Any], help: str, apply: Callable[[Any, Any], Any] | None = None) -> dict:
    """Field metadata: the CLI flag, its parser, its help, and how a parsed value becomes the field's value."""
    return {"flags": [{"flag": name, "parse": parse, "help": help, "apply": apply}]}


def _config_flags() -> dict:
    """The shared config's two run-size knobs, each its own flag."""

    def into(name):
        return lambda value_holder, value: dataclasses.replace(value_holder, **{name: value})

    return {
        "flags": [
            {
                "flag": "--epochs",
                "parse": int,
                "help": "BC epoch budget, shared by every agent",
                "apply": into("n_epochs"),
            },
            {
                "flag": "--min-steps",
                "parse": int,
                "help": "floor on BC gradient steps (small datasets get more passes)",
                "apply": into("min_gradient_steps"),
            },
        ]
    }


@dataclass(frozen=True)
class Profile:
    """How big a run is; each field with a ``flag`` can be overridden from the command line."""

    experiments: tuple[str, ...] = field(metadata=_flag("--experiments", _csv(str), "comma-separated experiments"))
    arms: tuple[str, ...] = field(metadata=_flag("--arms", _csv(str), "comma-separated arms"))
    depths: tuple[int, ...] = field(default=DEPTHS, metadata=_flag("--depths", _csv(int), "comma-separated depths K"))
    seeds: tuple[int, ...] = field(default=(0,), metadata=_flag("--seeds", _csv(int), "comma-separated training seeds"))
    n_episodes: int = field(default=30, metadata=_flag("--episodes", int, "evaluation episodes per cell"))
    n_demos: int = field(
        default=50, metadata=_flag("--demos", int, "expert rollouts per agent (the budget experiment varies it)")
    )
    budgets: tuple[int, ...] = field(
        default=BUDGETS, metadata=_flag("--budgets", _csv(int), "rollout budgets of the budget experiment")
    )
    config: AgentConfig = field(default=AgentConfig(), metadata=_config_flags())
    tuned_grid: tuple = field(
        default=tuple(sorted(TUNED_GRID.items())),
        metadata=_flag(
            "--tune-grid",
            _grid,
            "tuned-GRU grid as HIDDEN,..:LR,..:EPOCHS[:VAL_EPISODES] (default 128,256,512:0.001,0.0003:300:60)",
        ),
    )
    # The paper trains the tuned GRU's chosen config at every depth; the tuning itself uses seed 0. The paper
    # profile trains it at all three seeds, so Table 2 pairs it with the deliberative agent seed by seed.
    tuned_seeds: tuple[int, ...] = field(
        default=(0,),
        metadata=_flag("--tuned-seeds", _csv(int), "which of --seeds the tuned GRU trains on (paper: 0,1,2)"),
    )
    # RL runs of the recurrent-gap experiment: 100k env steps each (16 runs take about an hour of CPU).
    rl_steps: int = field(default=100_000, metadata=_flag("--rl-steps", int, "env-step budget of each RL run"))
    # rl_gap's runs: rl_gap.BUDGET_MULTIPLE (4) times the smallest budget of rl_targets' grid at which PPO on Hint
    # meets its K = 2 target on validation, 250k (a test holds this equal to the committed rl_targets rows).
    rl_gap_steps: int = field(
        default=1_000_000, metadata=_flag("--rl-gap-steps", int, "env-step budget of each rl_gap run")
    )
    rl_scale: int = field(
        default=1, metadata=_flag("--rl-scale", int, "divide every rl_targets and rl_gap budget by this (a smoke run)")
    )
    vlm_endpoint: str = field(
        default="",
        metadata=_flag("--vlm-endpoint", str, "an OpenAI-compatible chat endpoint serving a vision model (grounding)"),
    )
    vlm_model: str = field(default="default", metadata=_flag("--vlm-model", str, "the model name that endpoint serves"))
    regime: str = field(
        default="near_home",
        metadata=_flag(
            "--regime",
            str,
            f"target sampling, one of {', '.join(TARGET_SAMPLINGS)} (workspace: the paper's harder regime)",
        ),
    )
    agents: tuple[str, ...] = field(
        default=(),
        metadata=_flag(
            "--agents",
            _csv(str),
            "comma-separated agents to run (default all); an experiment with none of them runs all of its own",
        ),
    )

    def problems(self, known_experiments) -> list[str]:
        """Everything that would stop this profile from running, one line each (empty: it can run).

        ``known_experiments``: the experiment names, or a mapping from each name
        to its agents (then ``agents`` is checked against the chosen experiments).
        """
        out = []

        def check(ok: bool, line: str) -> None:
            if not ok:
                out.append(line)

        unknown = [e for e in self.experiments if e not in known_experiments]
        check(
            not unknown,
            f"--experiments: unknown {', '.join(map(repr, unknown))}; choose from {', '.join(known_experiments)}",
        )
        check(bool(self.experiments), "--experiments: give at least one experiment")
        if isinstance(known_experiments, dict) and self.agents and not unknown:
            offered = list(dict.fromkeys(a for e in self.experiments for a in known_experiments[e]))
            missing = [a for a in self.agents if a not in offered]
            check(
                not missing,
                f"--agents: {', '.join(map(repr, missing))} not in the chosen experiments; choose from "
                f"{', '.join(offered)}",
            )
        unknown = [a for a in self.arms if a not in ARMS]
        check(not unknown, f"--arms: unknown {', '.join(map(repr, unknown))}; known arms: {', '.join(ARMS)}")
        check(bool(self.arms), "--arms: give at least one arm")
        check(len(set(self.arms)) == len(self.arms), "--arms: an arm is listed twice")
        check(
            bool(self.depths) and all(1 <= k <= MAX_DEPTH for k in self.depths),
            f"--depths: each K must be in 1..{MAX_DEPTH}, got {self.depths}",
        )
        check(
            bool(self.seeds) and all(s >= 0 for s in self.seeds),
            f"--seeds: seeds must be integers >= 0, got {self.seeds}",
        )
        check(self.n_episodes >= 1, f"--episodes: must be >= 1, got {self.n_episodes}")
        check(self.n_demos >= 1, f"--demos: must be >= 1, got {self.n_demos}")
        check(
            bool(self.budgets) and all(b >= 1 for b in self.budgets),
            f"--budgets: each budget must be >= 1, got {self.budgets}",
        )
        check(self.config.n_epochs >= 1, f"--epochs: must be >= 1, got {self.config.n_epochs}")
        check(self.config.min_gradient_steps >= 0, f"--min-steps: must be >= 0, got {self.config.min_gradient_steps}")
        grid = dict(self.tuned_grid)
        check(
            all(1 <= h <= MAX_WIDTH for h in grid["hidden_sizes"])
            and all(math.isfinite(lr) and 0 < lr <= 1 for lr in grid["lrs"])
            and grid["epochs"] >= 1
            and grid["val_episodes"] >= 1,
            f"--tune-grid: hidden sizes must be in 1..{MAX_WIDTH}, learning rates finite in (0, 1], epochs and "
            f"validation episodes >= 1; got {grid}",
        )
        check(
            "recurrent" not in self.experiments or set(self.tuned_seeds) <= set(self.seeds),
            f"--tuned-seeds: {self.tuned_seeds} must be among --seeds {self.seeds}",
        )  # only the tuned GRU reads them
        check(self.rl_steps >= 1, f"--rl-steps: must be >= 1, got {self.rl_steps}")
        check(self.rl_gap_steps >= 1, f"--rl-gap-steps: must be >= 1, got {self.rl_gap_steps}")
        check(self.rl_scale >= 1, f"--rl-scale: must be >= 1, got {self.rl_scale}")
        check(
            self.regime in TARGET_SAMPLINGS,
            f"--regime: unknown {self.regime!r}; choose from {', '.join(TARGET_SAMPLINGS)}",
        )
        return out


def _field_flags():
    for f in dataclasses.fields(Profile):
        for i, flag in enumerate(f.metadata.get("flags", ())):
            yield f, f"profile_{f.name}_{i}", flag


def add_profile_flags(parser: argparse.ArgumentParser) -> None:
    """The flags of every overridable :class:`Profile` field."""
    for _field, dest, flag in _field_flags():
        parser.add_argument(flag["flag"], dest=dest, metavar=flag["flag"].lstrip("-").upper(), help=flag["help"])


def profile_from_args(base: Profile, args: argparse.Namespace, known_experiments) -> Profile:
    """``base`` with every flag given on the command line applied; :class:`ProfileError` lists all problems."""
    changes, problems = {}, []
    for f, dest, flag in _field_flags():
        text = getattr(args, dest, None)
        if text is None:
            continue
        try:
            value = flag["parse"](text)
        except (ValueError, TypeError):
            problems.append(f"{flag['flag']}: cannot read {text!r} ({flag['help']})")
            continue
        current = changes.get(f.name, getattr(base, f.name))
        try:
            changes[f.name] = flag["apply"](current, value) if flag["apply"] else value
        except SeqReachError as exc:  # a value the field's own type refuses (AgentConfig's checks)
            problems.append(f"{flag['flag']}: {exc}")
    if problems:
        raise ProfileError(problems)
    if "agents" not in changes and base.agents and isinstance(known_experiments, dict):
        # The profile's own agent choice names the agents of its own experiments; where the command
        # line picks other experiments, it keeps only the agents those offer (none left: all of theirs).
        offered = {
            a
            for e in changes.get("experiments", base.experiments)
            if e in known_experiments
            for a in known_experiments[e]
        }
        changes["agents"] = tuple(a for a in base.agents if a in offered)
    profile = dataclasses.replace(base, **changes)
    problems = profile.problems(known_experiments)
    if problems:
        raise ProfileError(problems)
    return profile


# The quick profile shows the whole story in about two minutes on two cores: within and cross
# (so the gate's headline row and its depth-1 control appear) and a small budget sweep (10 and 30
# rollouts; at 3 every agent scored 0 and the point cost a tenth of the run), on three arms and one
# seed, the paper's three agents, with 30 demos, 20 evaluation episodes and a reduced training
# budget it states. Its numbers are a preview; the paper profile holds the protocol.
QUICK_CONFIG = AgentConfig(n_epochs=40, min_gradient_steps=200)
QUICK_AGENTS = ("deliberative", "oracle", "reactive")  # the paper's three agents: no diagnostic or expert rows

PROFILES: dict[str, Profile] = {
    "quick": Profile(
        ("within", "cross", "budget"),
        ("panda", "kinova_gen3", "ur10e"),
        DEPTHS,
        (0,),
        n_episodes=20,
        n_demos=30,
        budgets=(10, 30),
        config=QUICK_CONFIG,
        agents=QUICK_AGENTS,
    ),
    "paper": Profile(
        (
            "within",
            "cross",
            "recurrent",
            "budget",
            "coding",
            "pointer",
            "zeroshot",
            "composition",
            "diagnosis",
            "grounding",
            "feasibility",
            "rl_targets",
            "rl_gap",
            "depth",
            "ceiling",
        ),
        SOURCE_ARMS,
        DEPTHS,
        (0, 1, 2),
        n_episodes=60,
        n_demos=100,
        tuned_seeds=(0, 1, 2),
    ),
}
