"""The one configuration every behavior-cloned agent shares."""

from __future__ import annotations

from dataclasses import asdict, dataclass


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
        if self.activation not in ("relu", "tanh"):
            raise ValueError(f"activation must be 'relu' or 'tanh', got {self.activation!r}")
        object.__setattr__(self, "trunk_sizes", tuple(int(s) for s in self.trunk_sizes))
        object.__setattr__(self, "critic_sizes", tuple(int(s) for s in self.critic_sizes))

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> "AgentConfig":
        return cls(**{k: v for k, v in data.items() if k in cls.__dataclass_fields__})


@dataclass(frozen=True)
class TrainStats:
    """What one training run used: the supervision a cell records beside its success."""

    n_trajectories: int
    n_samples: int
    n_epochs: int
    n_gradient_steps: int

    def to_dict(self) -> dict:
        return asdict(self)
