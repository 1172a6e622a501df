"""One architecture family for every agent: per-morphology encoder, shared trunk, per-morphology head.

As an SB3 ``ActorCriticPolicy``: the encoder is the features extractor (with the
observation normalization fitted on the arm's demonstrations), the trunk is the
actor half of the MLP extractor, and the head is the action net (with its
log-std). imitation's BC trains it unchanged and any SB3 algorithm can load it.
"""

from __future__ import annotations

import inspect

import gymnasium as gym
import numpy as np
import torch as th
from stable_baselines3.common.distributions import DiagGaussianDistribution
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn

_ACTIVATIONS = {"relu": nn.ReLU, "tanh": nn.Tanh}


def mlp(sizes: list[int], activation: str) -> nn.Sequential:
    layers: list[nn.Module] = []
    for n_in, n_out in zip(sizes[:-1], sizes[1:], strict=True):
        layers += [nn.Linear(n_in, n_out), _ACTIVATIONS[activation]()]
    return nn.Sequential(*layers)


class MorphologyEncoder(BaseFeaturesExtractor):
    """Observation of one arm -> embedding; holds that arm's observation normalization."""

    def __init__(self, observation_space: gym.spaces.Box, encoder_dim: int = 256, activation: str = "relu"):
        super().__init__(observation_space, features_dim=encoder_dim)
        n_obs = int(np.prod(observation_space.shape))
        self.register_buffer("obs_mean", th.zeros(n_obs))
        self.register_buffer("obs_std", th.ones(n_obs))
        self.net = mlp([n_obs, encoder_dim], activation)

    def fit_normalization(self, observations: np.ndarray) -> None:
        """Per-feature mean and std of ``observations`` (N, n_obs); constant features keep std 1."""
        obs = th.tensor(np.asarray(observations, dtype=np.float32))
        std = obs.std(dim=0)
        self.obs_mean.copy_(obs.mean(dim=0))
        self.obs_std.copy_(th.where(std > 1e-6, std, th.ones_like(std)))

    def forward(self, observations: th.Tensor) -> th.Tensor:
        return self.net((observations.flatten(1) - self.obs_mean) / self.obs_std)


class TrunkAndCritic(nn.Module):
    """SB3's MLP-extractor slot: the shared actor trunk, beside a per-morphology critic."""

    def __init__(self, feature_dim: int, trunk_sizes: tuple[int, ...], critic_sizes: tuple[int, ...], activation: str):
        super().__init__()
        self.trunk = mlp([feature_dim, *trunk_sizes], activation)
        self.critic = mlp([feature_dim, *critic_sizes], activation)
        self.latent_dim_pi = trunk_sizes[-1] if trunk_sizes else feature_dim
        self.latent_dim_vf = critic_sizes[-1] if critic_sizes else feature_dim

    def forward(self, features: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        return self.trunk(features), self.critic(features)

    def forward_actor(self, features: th.Tensor) -> th.Tensor:
        return self.trunk(features)

    def forward_critic(self, features: th.Tensor) -> th.Tensor:
        return self.critic(features)


def with_foreach_optimizer(kwargs: dict) -> dict:
    """SB3 policy kwargs whose optimizer uses torch's multi-tensor (``foreach``) update where it offers one.

    On the CPU torch defaults to the per-tensor loop, which gives the same
    weights bit for bit (tested) at several times the cost for a policy of
    many small tensors. A ``foreach`` the caller sets is kept. SB3 sets Adam's
    ``eps`` to 1e-5 only when it gets no ``optimizer_kwargs``, so where none
    are given that default is written out here.
    """
    optimizer_class = kwargs.get("optimizer_class", th.optim.Adam)
    if "foreach" not in inspect.signature(optimizer_class).parameters:
        return kwargs
    given = kwargs.get("optimizer_kwargs")
    if given is None:
        given = {"eps": 1e-5} if optimizer_class == th.optim.Adam else {}  # ActorCriticPolicy.__init__'s own default
    return {**kwargs, "optimizer_kwargs": {"foreach": True, **given}}


class UnvalidatedGaussian:
    """Mixin for SB3 actor-critic policies: the diagonal Gaussian SB3 builds, without torch's argument checks.

    ``DiagGaussianDistribution`` builds ``Normal(mean, ones_like(mean) * exp(log_std))``
    at every forward, and torch validates both arguments each time (an
    all-reduce per check, most of a small batch's forward). The distribution
    here is the same ``Normal`` of the same tensors, so its samples, log
    probabilities and entropies are the same; only the checks are skipped.
    Other distributions are SB3's own.
    """

    def _get_action_dist_from_latent(self, latent_pi: th.Tensor):
        if type(self.action_dist) is not DiagGaussianDistribution:
            return super()._get_action_dist_from_latent(latent_pi)
        mean_actions = self.action_net(latent_pi)
        std = th.ones_like(mean_actions) * self.log_std.exp()
        self.action_dist.distribution = th.distributions.Normal(mean_actions, std, validate_args=False)
        return self.action_dist


class SeqReachPolicy(UnvalidatedGaussian, ActorCriticPolicy):
    """The agents' ``ActorCriticPolicy``; ``policy.mlp_extractor.trunk`` is the shared trunk.

    Args (beyond ``ActorCriticPolicy``'s): ``encoder_dim``, ``trunk_sizes``,
    ``critic_sizes``, ``activation``: see :class:`~policies.config.AgentConfig`.
    """

    def __init__(
        self,
        observation_space,
        action_space,
        lr_schedule,
        *,
        encoder_dim: int = 256,
        trunk_sizes: tuple[int, ...] = (256, 256),
        critic_sizes: tuple[int, ...] = (256,),
        activation: str = "relu",
        **kwargs,
    ):
        self.trunk_sizes = tuple(trunk_sizes)
        self.critic_sizes = tuple(critic_sizes)
        self.activation = activation
        kwargs.setdefault("features_extractor_class", MorphologyEncoder)
        kwargs.setdefault("features_extractor_kwargs", {"encoder_dim": encoder_dim, "activation": activation})
        super().__init__(observation_space, action_space, lr_schedule, **with_foreach_optimizer(kwargs))

    def _build_mlp_extractor(self) -> None:
        self.mlp_extractor = TrunkAndCritic(self.features_dim, self.trunk_sizes, self.critic_sizes, self.activation)

    @property
    def encoder(self) -> MorphologyEncoder:
        return self.features_extractor

    @property
    def trunk(self) -> nn.Module:
        return self.mlp_extractor.trunk

    def head_modules(self) -> list[nn.Module]:
        """The per-morphology output side: action net, value net (log-std is a parameter of its own)."""
        return [self.action_net, self.value_net]


def policy_kwargs(config) -> dict:
    """``policy_kwargs`` that build a :class:`SeqReachPolicy` from an ``AgentConfig``."""
    return {
        "encoder_dim": config.encoder_dim,
        "trunk_sizes": config.trunk_sizes,
        "critic_sizes": config.critic_sizes,
        "activation": config.activation,
    }


def build_policy(observation_space, action_space, config, *, seed: int) -> SeqReachPolicy:
    """A freshly initialized policy; ``seed`` fixes torch's initialization."""
    th.manual_seed(seed)
    return SeqReachPolicy(observation_space, action_space, lambda _: config.learning_rate, **policy_kwargs(config))
