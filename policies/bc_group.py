"""Many BC trainings in one pass: the lean engine's loop over a stack of models, bit for bit each one's own.

A BC cell trains a small network (a 256-wide MLP) on a few thousand samples, so
one training runs well under the core's matmul peak: each minibatch step is a
dozen small kernels and their dispatch. Trainings of one shape (the seeds of a
cell, the arms of a view, the budget sweep's sizes) run here as one network
whose parameters are stacked on a leading model axis: a layer is one
``baddbmm`` over the stack instead of one ``addmm`` per model, and one Adam
update covers every model.

Each model keeps what it has when trained alone (:func:`policies.bc.fit_bc`,
lean engine): its own initialisation, observation normalization, data, torch
generator (so its own minibatch order), number of steps and Adam state. The
stacked kernels compute each model's slice with the same operations as the
one-model path, and on the pinned math path (:func:`policies.pin_math`) with
the same bits: ``tests/test_bc_group.py`` checks the weights against
one-model trainings of different seeds, arms and dataset sizes. A model whose
budget ends is taken out of the stack (its slices copied back), and the others
go on.

Which trainings can share a stack: :func:`group_shape`, the layer sizes,
activation, optimizer settings and minibatch size (a dataset smaller than one
batch trains on batches of its own size, so it groups with datasets of that
size only).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import torch as th
from torch import nn

from policies.config import AgentConfig
from policies.network import SeqReachPolicy
from policies.resume import ResumePoint
from seqreach_gym.errors import InvalidArgumentError

_ACTIVATIONS = {nn.ReLU: th.relu, nn.Tanh: th.tanh}


@dataclass
class Member:
    """One training of a group: a policy with its normalization fitted, its data and its budget."""

    policy: SeqReachPolicy
    obs: np.ndarray
    acts: np.ndarray
    config: AgentConfig
    n_epochs: int
    seed: int

    @property
    def batch(self) -> int:
        return min(self.config.batch_size, len(self.obs))

    @property
    def per_epoch(self) -> int:
        return max(1, len(self.obs) // self.batch)

    @property
    def steps(self) -> int:
        return self.n_epochs * self.per_epoch


def actor_layers(policy: SeqReachPolicy) -> list[tuple[nn.Linear, Callable | None]]:
    """The linear layers BC's loss runs through, in order, each with the activation after it (None: the head)."""
    layers: list[tuple[nn.Linear, Callable | None]] = []
    for sequential in (policy.encoder.net, policy.mlp_extractor.trunk):
        modules = list(sequential)
        if len(modules) % 2:
            raise InvalidArgumentError(f"{type(policy).__name__}: expected Linear/activation pairs, got {sequential}")
        for linear, activation in zip(modules[::2], modules[1::2], strict=True):
            if not isinstance(linear, nn.Linear) or type(activation) not in _ACTIVATIONS:
                raise InvalidArgumentError(f"{type(policy).__name__}: a layer the group engine cannot stack: {linear}")
            layers.append((linear, _ACTIVATIONS[type(activation)]))
    layers.append((policy.action_net, None))
    return layers


def group_shape(member: Member) -> tuple:
    """What trainings must share to run in one stack: layer shapes and activations, optimizer and loss settings,
    the action distribution and the minibatch size."""
    c = member.config
    layers = tuple((tuple(lin.weight.shape), act.__name__ if act else None) for lin, act in actor_layers(member.policy))
    return (
        type(member.policy).__name__,
        layers,
        tuple(member.policy.log_std.shape),
        c.learning_rate,
        c.ent_weight,
        c.l2_weight,
        member.batch,
    )


class _StackedLinear(th.autograd.Function):
    """``baddbmm(bias, x, weight.transpose(1, 2))``, with the gradients ``addmm`` computes for ``nn.Linear``.

    Autograd's own ``baddbmm`` backward forms the weight's gradient as ``xᵀ·g`` and transposes it; ``nn.Linear``'s
    ``addmm`` forms ``gᵀ·x`` directly (its weight enters transposed, column-major), and the two products round
    differently. This backward forms each slice's gradients as ``addmm``'s does.
    """

    @staticmethod
    def forward(x: th.Tensor, weight: th.Tensor, bias: th.Tensor) -> th.Tensor:
        return th.baddbmm(bias, x, weight.transpose(1, 2))

    @staticmethod
    def setup_context(ctx, inputs, output) -> None:
        ctx.save_for_backward(inputs[0], inputs[1])

    @staticmethod
    def backward(ctx, grad: th.Tensor):
        x, weight = ctx.saved_tensors
        grad_x = th.bmm(grad, weight) if ctx.needs_input_grad[0] else None
        return grad_x, th.bmm(grad.transpose(1, 2), x), grad.sum(1, keepdim=True)


def _stacked(tensors: Sequence[th.Tensor]) -> th.Tensor:
    return th.stack([t.detach() for t in tensors]).requires_grad_(True)


class _Stack:
    """The actor parameters of several policies, stacked on a leading model axis, with their Adam."""

    def __init__(self, members: list[Member], optimizer: Callable, state: list[dict] | None = None):
        self.members = members
        per_model = [actor_layers(m.policy) for m in members]
        self.activations = [act for _, act in per_model[0]]
        self.weights = [_stacked([layers[i][0].weight for layers in per_model]) for i in range(len(per_model[0]))]
        # a bias of shape (M, 1, out): baddbmm broadcasts it over the minibatch as addmm does a (out,) bias
        self.biases = [_stacked([layers[i][0].bias[None] for layers in per_model]) for i in range(len(per_model[0]))]
        self.log_std = _stacked([m.policy.log_std[None] for m in members])
        self.mean = th.stack([m.policy.encoder.obs_mean[None] for m in members])
        self.std = th.stack([m.policy.encoder.obs_std[None] for m in members])
        self.optimizer = optimizer(self.parameters(), members[0].config.learning_rate)
        if state is not None:
            self._load_adam(state)

    def parameters(self) -> list[th.Tensor]:
        return [*self.weights, *self.biases, self.log_std]

    def loss(self, obs: th.Tensor, acts: th.Tensor, ent_weight: float, l2_weight: float) -> th.Tensor:
        """Each model's BC loss on its minibatch (``obs`` (M, B, n_obs), ``acts`` (M, B, n_act)), shape (M,):
        :func:`policies.bc.bc_loss`'s operations on each slice."""
        x = (obs - self.mean) / self.std
        for weight, bias, activation in zip(self.weights, self.biases, self.activations, strict=True):
            x = _StackedLinear.apply(x, weight, bias)
            if activation is not None:
                x = activation(x)
        std = th.ones_like(x) * self.log_std.exp()
        dist = th.distributions.Normal(x, std, validate_args=False)
        loss = -dist.log_prob(acts).sum(dim=2).mean(dim=1) - ent_weight * dist.entropy().sum(dim=2).mean(dim=1)
        if l2_weight:
            squares = [th.sum(th.square(w), dim=tuple(range(1, w.dim()))) for w in self.parameters()]
            loss = loss + l2_weight * sum(squares) / 2
        return loss

    def adam_state(self) -> list[dict]:
        """Each model's Adam state, per stacked parameter: its slices of ``exp_avg`` and ``exp_avg_sq``, and its
        step."""
        return [self.adam_state_of(k) for k in range(len(self.members))]

    def adam_state_of(self, k: int) -> dict:
        """:meth:`adam_state` of member ``k`` alone."""
        out = {}
        for i, p in enumerate(self.parameters()):
            state = self.optimizer.state.get(p)
            out[i] = None if not state else {n: (v if n == "step" else v[k]).clone() for n, v in state.items()}
        return out

    def _load_adam(self, state: list[dict]) -> None:
        for i, p in enumerate(self.parameters()):
            slices = [s[i] for s in state]
            if slices[0] is None:
                continue
            self.optimizer.state[p] = {
                k: (slices[0][k].clone() if k == "step" else th.stack([s[k] for s in slices])) for k in slices[0]
            }

    def write_back(self, m: int) -> None:
        """Copy model ``m``'s slices into its policy's parameters."""
        with th.no_grad():
            for (linear, _), weight, bias in zip(
                actor_layers(self.members[m].policy), self.weights, self.biases, strict=True
            ):
                linear.weight.copy_(weight[m])
                linear.bias.copy_(bias[m, 0])
            self.members[m].policy.log_std.copy_(self.log_std[m, 0])


def fit_lean_group(
    members: Sequence[Member],
    optimizer: Callable,
    on_done: Callable[[int], None] | None = None,
    points: Sequence[ResumePoint | None] | None = None,
) -> list[int]:
    """Train every member in place, as :func:`policies.bc.fit_bc`'s lean engine trains it alone; returns each one's
    gradient steps. ``optimizer(parameters, lr)`` is the one-model path's (:func:`policies.bc.adam`); ``on_done(i)``
    is called as member ``i``'s training ends (its policy holds its final weights). Members must share
    :func:`group_shape`.

    ``points``: a resume point per member (or None). While the stack trains, each member's state (weights, Adam
    state, minibatch generator and order, step) is saved to its point when one is due; a member whose point holds
    a state goes on from it. Members resumed at one step train as one stack, the fresh ones as another: each
    model's result does not depend on its stack, so the resumed training gives the same weights.
    """
    members = list(members)
    if not members:
        return []
    shapes = {group_shape(m) for m in members}
    if len(shapes) > 1:
        raise InvalidArgumentError(f"a group trains models of one shape; got {len(shapes)} shapes: {sorted(shapes)}")
    points = list(points) if points is not None else [None] * len(members)
    restored = [None if point is None else point.restore_state() for point in points]
    for i, m in enumerate(members):
        if m.steps == 0:
            m.policy.set_training_mode(False)
            if on_done is not None:
                on_done(i)
    stacks: dict[int, list[int]] = {}
    for i, m in enumerate(members):
        if m.steps > 0:
            stacks.setdefault(0 if restored[i] is None else int(restored[i]["step"]), []).append(i)
    for start, indices in sorted(stacks.items(), reverse=True):  # the resumed ones first: they end soonest
        _train_stack(members, indices, start, restored, points, optimizer, on_done)
    return [m.steps for m in members]


def _member_state(stack: _Stack, k: int, step: int, generator: th.Generator, order: th.Tensor | None) -> dict:
    """What member ``k`` of ``stack`` needs to go on at ``step``: its slices, Adam state, generator and order."""
    return {
        "step": step,
        "weights": [w[k].detach().clone() for w in stack.weights],
        "biases": [b[k].detach().clone() for b in stack.biases],
        "log_std": stack.log_std[k].detach().clone(),
        "adam": stack.adam_state_of(k),
        "rng": generator.get_state(),
        "order": order,
    }


def _restore_member(member: Member, state: dict) -> None:
    with th.no_grad():
        layers = actor_layers(member.policy)
        for (linear, _), weight, bias in zip(layers, state["weights"], state["biases"], strict=True):
            linear.weight.copy_(weight)
            linear.bias.copy_(bias[0])
        member.policy.log_std.copy_(state["log_std"][0])


def _train_stack(members, indices, start, restored, points, optimizer, on_done) -> None:
    """Train ``members[indices]``, all at step ``start`` (their ``restored`` states where ``start`` > 0), as one
    stack that shrinks as members end."""
    c, batch = members[indices[0]].config, members[indices[0]].batch
    data = {
        i: (th.tensor(members[i].obs, dtype=th.float32), th.tensor(members[i].acts, dtype=th.float32)) for i in indices
    }
    generators = {i: th.Generator().manual_seed(members[i].seed) for i in indices}
    orders: dict[int, th.Tensor | None] = dict.fromkeys(indices)
    adam = None
    if start:
        for i in indices:
            _restore_member(members[i], restored[i])
            generators[i].set_state(restored[i]["rng"])
            orders[i] = restored[i]["order"]
        adam = [restored[i]["adam"] for i in indices]
    for i in indices:
        members[i].policy.set_training_mode(True)
    active = list(indices)
    stack = _Stack([members[i] for i in active], optimizer, adam)
    step = start
    # each member's share of the stack's CPU seconds, for its resume point (a stretch is split among the members in
    # it), on top of what a restored point had spent
    owed = {i: float(restored[i]["cpu_seconds"]) if start else 0.0 for i in indices}
    clock = time.process_time()

    def settle() -> None:
        nonlocal clock
        now = time.process_time()
        for i in active:
            owed[i] += (now - clock) / len(active)
        clock = now

    while active:
        obs_rows, act_rows = [], []
        for i in active:
            within = step % members[i].per_epoch
            if within == 0:
                orders[i] = th.randperm(len(data[i][0]), generator=generators[i])
            index = orders[i][within * batch : (within + 1) * batch]
            obs_rows.append(data[i][0][index])
            act_rows.append(data[i][1][index])
        loss = stack.loss(th.stack(obs_rows), th.stack(act_rows), c.ent_weight, c.l2_weight)
        stack.optimizer.zero_grad(set_to_none=True)
        loss.sum().backward()
        stack.optimizer.step()
        step += 1
        finished = [k for k, i in enumerate(active) if members[i].steps == step]
        if finished:
            settle()
        for k in finished:
            stack.write_back(k)
            members[active[k]].policy.set_training_mode(False)
            if on_done is not None:
                on_done(active[k])
            if points[active[k]] is not None:
                points[active[k]].clear()
        if finished:
            keep = [k for k in range(len(active)) if k not in finished]
            state = stack.adam_state()
            active = [active[k] for k in keep]
            if active:
                for k in keep:
                    stack.write_back(k)  # the survivors' weights, to restack from their policies
                stack = _Stack([members[i] for i in active], optimizer, [state[k] for k in keep])
        due = [k for k, i in enumerate(active) if points[i] is not None and points[i].due()]
        if due:  # one member due: all are saved, so that they resume at one step, as one stack
            settle()
            for k, i in enumerate(active):
                if points[i] is not None:
                    points[i].save_state(_member_state(stack, k, step, generators[i], orders[i]), owed[i])
