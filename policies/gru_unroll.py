"""The training pass of a one-layer ``nn.GRU`` over padded sequences, with its backward written out.

``nn.GRU`` on CPU unrolls in C++, but its autograd backward is one graph node
per step and per gate op, and it adds each step's weight gradient into
``weight_hh`` separately: small products of the batch's few rows (8 sequences
in sequence BC), each followed by a full-size accumulation. Here the backward
walks the steps once with two small products per step (the state gradient),
and the weight gradients are single products over all steps. Rows are sorted
by length, so steps past a sequence's end are not computed at all (about a
third of a padded batch of whole episodes).

The function is ``nn.GRU``'s on every valid step, with the same gradients to
rounding (tests compare both in float64); outputs past a row's length are 0.
"""

from __future__ import annotations

import torch as th
from torch import nn

from seqreach_gym.errors import InvalidArgumentError


class _GRURecurrence(th.autograd.Function):
    """``h_t`` for time-major input projections ``gi (T, B, 3H)``; ``active[t]`` rows still run at step ``t``."""

    @staticmethod
    def forward(ctx, gi, h0, w_hh, b_hh, active):
        steps, rows, h3 = gi.shape
        h = h3 // 3
        out, gh = gi.new_zeros(steps, rows, h), gi.new_zeros(steps, rows, h3)
        rz, n = gi.new_zeros(steps, rows, 2 * h), gi.new_zeros(steps, rows, h)
        w_t = w_hh.t().contiguous()  # MKL runs the few-row product faster on it than on a transposed view
        views = zip(
            gi[..., : 2 * h].unbind(0),
            gi[..., 2 * h :].unbind(0),
            gh.unbind(0),
            rz.unbind(0),
            n.unbind(0),
            out.unbind(0),
            strict=True,
        )
        state = h0
        for t, step in enumerate(views):
            b = active[t]
            gi_rz, gi_n, gh_t, rz_t, n_t, out_t = step if b == rows else (v[:b] for v in step)
            previous = state if len(state) == b else state[:b]
            th.addmm(b_hh, previous, w_t, out=gh_t)
            th.sigmoid(th.add(gi_rz, gh_t[:, : 2 * h]), out=rz_t)  # reset and update gates
            th.tanh(th.addcmul(gi_n, rz_t[:, :h], gh_t[:, 2 * h :]), out=n_t)
            state = th.addcmul(n_t, rz_t[:, h:], previous - n_t, out=out_t)  # (1 - z) n + z h
        ctx.save_for_backward(h0, out, gh, rz, n, w_hh)
        ctx.active = active
        return out

    @staticmethod
    @th.autograd.function.once_differentiable
    def backward(ctx, grad_out):
        h0, out, gh, rz, n, w_hh = ctx.saved_tensors
        active = ctx.active
        steps, rows, h = out.shape
        running = th.arange(rows)[None, :] < th.tensor(active)[:, None]
        d_all = grad_out * running[..., None]  # dL/dh_t, completed in place step by step below
        previous = th.cat((h0[None], out[:-1]))
        r, z = rz[..., :h], rz[..., h:]
        d_n = (1 - z) * (1 - n * n)  # dh_t / d(pre-tanh candidate)
        # dL/d(gh_t) = [d, d, d] * coefficients_t, per gate (reset, update, candidate)
        coefficients = th.cat((d_n * gh[..., 2 * h :] * r * (1 - r), (previous - n) * z * (1 - z), d_n * r), -1)
        d_gh = th.zeros_like(gh)
        d_state = None
        for t in range(steps - 1, -1, -1):
            b = active[t]
            d = d_all[t] if b == rows else d_all[t, :b]
            if d_state is not None:
                d[: len(d_state)] += d_state  # rows that ended at t get nothing from later steps
            gate = th.mul(d.repeat(1, 3), coefficients[t, :b], out=d_gh[t, :b])
            d_state = th.addmm(d * z[t, :b], gate, w_hh)
        d_h0 = d_state if len(d_state) == rows else th.cat((d_state, d_state.new_zeros(rows - len(d_state), h)))
        d_gi = th.cat((d_gh[..., : 2 * h], d_all * d_n), -1)
        flat = d_gh.reshape(steps * rows, 3 * h)
        return d_gi, d_h0, flat.t() @ previous.reshape(steps * rows, h), flat.sum(0), None


def gru_unroll(gru: nn.GRU, inputs: th.Tensor, lengths: th.Tensor) -> th.Tensor:
    """``gru``'s outputs ``(B, T, H)`` for batch-first ``inputs (B, T, D)`` from zero states.

    Row ``i`` runs for ``lengths[i]`` steps; its outputs after that are 0. Rows
    may come in any order (they are sorted here and put back).
    """
    if gru.num_layers != 1 or gru.bidirectional or not gru.bias or not gru.batch_first:
        raise InvalidArgumentError("gru_unroll runs one-layer, unidirectional, batch-first GRUs with biases")
    lengths = th.as_tensor(lengths, dtype=th.int64)
    order = th.argsort(lengths, descending=True, stable=True)
    in_order = bool(th.equal(order, th.arange(len(order))))
    ordered = lengths[order].tolist()
    counts = th.bincount(th.as_tensor(ordered), minlength=inputs.shape[1] + 1).flip(0).cumsum(0).flip(0)
    active = counts[1 : inputs.shape[1] + 1].tolist()  # rows with length > t
    x = inputs if in_order else inputs[order]
    gi = nn.functional.linear(x.transpose(0, 1), gru.weight_ih_l0, gru.bias_ih_l0)
    out = _GRURecurrence.apply(
        gi, x.new_zeros(len(x), gru.hidden_size), gru.weight_hh_l0, gru.bias_hh_l0, active
    ).transpose(0, 1)
    return out if in_order else out[th.argsort(order)]
