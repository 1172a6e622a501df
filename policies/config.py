"""The one configuration every behavior-cloned agent shares."""

from __future__ import annotations

import math
import numbers
import os
from dataclasses import asdict, dataclass

from seqreach_gym.errors import InvalidArgumentError

MAX_WIDTH = 8192  # the widest layer a config (and so a checkpoint) may declare
MAX_LAYERS = 16  # trunk and critic layers together
RECURRENT_CELL_NAMES = ("gru", "lstm")  # the sequence policies' cells (policies.recurrent.RECURRENT_CELLS)
# BC trainings of one shape that the benchmark runner stacks (policies.bc_group): only where GROUP_MIN or more share
# a shape, in stacks of at most GROUP_SIZE. On 2 busy cores a stack of 2 runs at 0.91-1.00 the speed of its models
# trained one by one, of 4 at 0.97-1.16, of 8 at 1.21-1.27 and of 16 at 1.21-1.30 (benchmarks/throughput.py --only
# groups); smaller sets train alone, in their cells, and stacks of 8 keep a run's workers evenly busy.
GROUP_SIZE = 8
GROUP_MIN = 8
DEFAULT_EVERY_S = 60.0  # seconds between resume saves; SEQREACH_RESUME_EVERY_S overrides it (0: after every epoch)


@dataclass(frozen=True)
class AgentConfig:
    """Architecture, optimizer, batch size and epoch budget, identical for every agent.

    Attributes:
        encoder_dim: Width of the per-morphology encoder (observation -> embedding).
        trunk_sizes: Hidden sizes of the shared, morphology-invariant trunk.
        critic_sizes: Hidden sizes of the per-morphology critic (RL only; BC ignores it).
        activation: ``"relu"`` or ``"tanh"``.
        learning_rate: Adam learning rate.
        batch_size: BC minibatch size.
        n_epochs: Passes over the demonstrations.
        min_gradient_steps: A floor on minibatch steps: a dataset too small to get that many in
            ``n_epochs`` passes trains for more passes (0: no floor).
        ent_weight: imitation BC's entropy bonus weight.
        l2_weight: imitation BC's L2 penalty weight (0 keeps a frozen trunk bit-identical).
    """

    encoder_dim: int = 256
    trunk_sizes: tuple[int, ...] = (256, 256)
    critic_sizes: tuple[int, ...] = (256,)
    activation: str = "relu"
    learning_rate: float = 1e-3
    batch_size: int = 256
    # Fixed by the convergence rule on held-out demonstrations (benchmarks/convergence.py,
    # results/convergence/budget.md): the held-out action error of depth-1 agents on 100
    # rollouts is still falling at the study's 300-epoch cap; the floor is what 300 epochs give
    # the smallest 100-rollout depth-1 dataset (kinova_gen3, 5 steps a pass).
    n_epochs: int = 300
    min_gradient_steps: int = 1500
    ent_weight: float = 1e-3
    l2_weight: float = 0.0

    def __post_init__(self) -> None:
        """Refuses, naming the field, what training could not use or :func:`policies.load` would not read back."""
        if self.activation not in ("relu", "tanh"):
            raise InvalidArgumentError(f"activation must be 'relu' or 'tanh', got {self.activation!r}")
        for name in ("trunk_sizes", "critic_sizes"):
            sizes = getattr(self, name)
            if isinstance(sizes, (str, bytes)) or not hasattr(sizes, "__iter__"):
                raise InvalidArgumentError(f"{name} must be a sequence of ints, got {sizes!r}")
            object.__setattr__(self, name, tuple(sizes))
        if not self.trunk_sizes:
            raise InvalidArgumentError("trunk_sizes must hold at least one layer, got ()")
        if len(self.trunk_sizes) + len(self.critic_sizes) > MAX_LAYERS:
            raise InvalidArgumentError(
                f"trunk_sizes and critic_sizes hold {len(self.trunk_sizes) + len(self.critic_sizes)} "
                f"layers together; at most {MAX_LAYERS}"
            )
        for name, value in (
            ("encoder_dim", self.encoder_dim),
            *((f"trunk_sizes[{i}]", w) for i, w in enumerate(self.trunk_sizes)),
            *((f"critic_sizes[{i}]", w) for i, w in enumerate(self.critic_sizes)),
        ):
            _check_int(name, value, 1, MAX_WIDTH)
        object.__setattr__(self, "trunk_sizes", tuple(int(w) for w in self.trunk_sizes))
        object.__setattr__(self, "critic_sizes", tuple(int(w) for w in self.critic_sizes))
        _check_int("batch_size", self.batch_size, 1, None)
        _check_int("n_epochs", self.n_epochs, 0, None)  # 0: no training (an untrained agent); the CLI asks for >= 1
        _check_int("min_gradient_steps", self.min_gradient_steps, 0, None)
        for name, low_open in (("learning_rate", True), ("ent_weight", False), ("l2_weight", False)):
            value = getattr(self, name)
            ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
            if not ok or value < 0 or (low_open and value == 0):
                raise InvalidArgumentError(
                    f"{name} must be a finite number {'> 0' if low_open else '>= 0'}, got {value!r}"
                )

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> AgentConfig:
        return cls(**{k: v for k, v in data.items() if k in cls.__dataclass_fields__})


def _check_int(name: str, value: object, low: int, high: int | None) -> None:

    ok = (
        isinstance(value, numbers.Integral)
        and not isinstance(value, bool)
        and value >= low
        and (high is None or value <= high)
    )
    if not ok:
        bounds = f"in {low}..{high}" if high is not None else f">= {low}"
        raise InvalidArgumentError(f"{name} must be an int {bounds}, got {value!r}")


def check_seed(seed: object, name: str = "seed") -> int:
    """``seed`` as an int, or :class:`InvalidArgumentError` unless it is an int >= 0 (not None, a string or a bool)."""
    _check_int(name, seed, 0, None)
    return int(seed)


def check_config(config: object) -> AgentConfig:
    """``config`` itself, None as the default config, else :class:`InvalidArgumentError` (a dict is not a config)."""
    if config is None:
        return AgentConfig()
    if not isinstance(config, AgentConfig):
        raise InvalidArgumentError(
            f"config must be a policies.AgentConfig (or None for the default), got {type(config).__name__}; "
            "for a dict use AgentConfig(**d)"
        )
    return config


@dataclass(frozen=True)
class TrainStats:
    """What one training run used: the supervision a cell records beside its success."""

    n_trajectories: int
    n_samples: int
    n_epochs: int
    n_gradient_steps: int

    def to_dict(self) -> dict:
        return asdict(self)


def group_min(value: int | str | None = None) -> int:
    """The fewest BC trainings of one shape the runner stacks: ``value``, else ``SEQREACH_GROUP_MIN``, else
    :data:`GROUP_MIN`; :class:`InvalidArgumentError` unless it is an int >= 2."""
    if value is None:
        value = os.environ.get("SEQREACH_GROUP_MIN", GROUP_MIN)
    try:
        number = int(value)
    except (TypeError, ValueError):
        number = 0
    if number < 2 or str(number) != str(value).strip():
        raise InvalidArgumentError(
            f"the smallest training group (SEQREACH_GROUP_MIN in the environment) must be an int >= 2, got {value!r}"
        )
    return number


def resume_interval(every_s: float | str | None = None, default: float | None = None) -> float:
    """Seconds between resume saves: ``every_s``, else ``SEQREACH_RESUME_EVERY_S``, else ``default`` (None:
    :data:`DEFAULT_EVERY_S`); :class:`InvalidArgumentError` unless it is a number >= 0."""
    if every_s is None:
        every_s = os.environ.get("SEQREACH_RESUME_EVERY_S", DEFAULT_EVERY_S if default is None else default)
    try:
        value = float(every_s)
    except (TypeError, ValueError):
        value = float("nan")
    if not value >= 0:
        raise InvalidArgumentError(
            "the resume interval (every_s, or SEQREACH_RESUME_EVERY_S in the environment) "
            f"must be a number of seconds >= 0, got {every_s!r}"
        )
    return value
