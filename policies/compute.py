"""How torch computes in this suite's processes: one thread for env-bound RL.

On a machine of few cores, torch's default of one thread per core makes RL on
these envs several times slower (each update is small, so the threads mostly wait
on each other and on the env steps, which run on the same cores), and changes the
policy it learns (reductions in another order). :func:`policies.zoo.make_learner`,
:func:`policies.recurrent_ppo`, :func:`policies.to_ppo` and :func:`policies.to_recurrent_ppo`
therefore set torch to :data:`RL_TORCH_THREADS` threads for the process (their
``torch_threads`` argument; None leaves it as it is), and a
:class:`~policies.vec_env.SeqReachVecEnv` that an SB3 learner resets at more threads
warns once. ``docs/performance.md`` has the measured ratio.
"""

from __future__ import annotations

import warnings

from seqreach_gym.errors import InvalidArgumentError

RL_TORCH_THREADS = 1  # what the RL constructors set; None in their torch_threads keeps the process's setting
_warned = False


def set_rl_threads(threads: int | None = RL_TORCH_THREADS) -> None:
    """``torch.set_num_threads(threads)`` for the process (None: leave it), checked as an int >= 1."""
    if threads is None:
        return
    if isinstance(threads, bool) or not isinstance(threads, int) or threads < 1:
        raise InvalidArgumentError(f"torch_threads must be an int >= 1 or None (leave torch as it is), got {threads!r}")
    import torch

    torch.set_num_threads(threads)


def warn_if_threaded(where: str) -> None:
    """Warn once a process when torch runs more than one thread where env-bound RL starts (``where``)."""
    global _warned
    import sys

    if _warned or "torch" not in sys.modules:
        return
    import torch

    if torch.get_num_threads() > 1:
        _warned = True
        warnings.warn(
            f"{where}: torch runs {torch.get_num_threads()} threads; RL on these envs is env-bound, and on few cores "
            "that makes it several times slower and changes the policy it learns. torch.set_num_threads(1) first "
            "(policies.zoo.make_learner and policies.recurrent_ppo do it for you).",
            stacklevel=3,
        )
