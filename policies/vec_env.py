"""An SB3 ``VecEnv`` on the batched step path: N envs of one task in one Python call per step.

:class:`SeqReachVecEnv` gives PPO, RecurrentPPO and any other SB3 algorithm the
transitions a ``DummyVecEnv`` of ``gym.make`` envs would give them, the same
bit for bit (observations, rewards, dones, infos with ``TimeLimit.truncated``
and ``terminal_observation``, auto-reset, seeding through ``seed()``; tested),
while the N envs advance as one :class:`~wrappers.batch.ViewBatch`.
``VecNormalize``, ``VecMonitor`` and the other SB3 wrappers work on top.

Example:
    >>> from stable_baselines3 import PPO
    >>> venv = make_vec_env("SeqReach-panda-K2-Hint-v0", n_envs=4, seed=0)
    >>> model = PPO("MlpPolicy", venv, n_steps=64, batch_size=64).learn(256)
"""

from __future__ import annotations

import sys
import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv, VecMonitor

from policies.compute import warn_if_threaded
from policies.config import check_seed
from seqreach_gym.errors import InvalidArgumentError
from seqreach_gym.keys import TaskKey
from seqreach_gym.registration import make
from wrappers.batch import ViewBatch, batchable

# Settings the batch reads from its envs at every step (one value for every row), and those fixed when they are made.
SHARED_BY_ROWS = frozenset({"reward_type", "subgoal_bonus", "max_episode_steps"})
FIXED_AT_MAKE = frozenset(
    {"arm", "depth", "success_threshold", "thresholds", "max_joint_delta", "frame_skip", "model", "target_sampling"}
)


class SeqReachVecEnv(VecEnv):
    """``n_envs`` envs of ``key`` as an SB3 vector env, stepped together.

    Args:
        key: A SeqReach task (a :class:`TaskKey` or an env id), bare or in a view
            that :func:`wrappers.batch.batchable` accepts.
        n_envs: How many envs.
        **env_kwargs: What ``seqreach_gym.make(key, **env_kwargs)`` takes (e.g. ``target_sampling``).

    ``get_attr``, ``set_attr`` and ``env_method`` reach the bare env of each
    index (the view's attributes, such as ``layout``, come from the view);
    ``env_is_wrapped`` is False for every wrapper class, as nothing wraps the rows.
    """

    def __init__(self, key: TaskKey | str, n_envs: int, **env_kwargs):
        self.key = TaskKey.coerce(key)
        self.views = ViewBatch(self.key, n_envs, **env_kwargs)
        self.envs = self.views.envs
        super().__init__(self.views.n, self.views.observation_space, self.views.action_space)
        self._actions: np.ndarray | None = None
        self._warned_recurrent = False

    # ------------------------------------------------------------- VecEnv API
    def reset(self):
        self._warn_on_stock_lstm()
        warn_if_threaded(f"SeqReachVecEnv({self.key}).reset")
        observation, infos = self.views.reset(seeds=self._seeds, options=[o or None for o in self._options])
        self.reset_infos = infos
        self._reset_seeds()
        self._reset_options()
        return self._copy(observation)

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self):
        if self._actions is None:
            raise InvalidArgumentError("step_wait() called without step_async(actions) first")
        out = self.views.step(np.asarray(self._actions))
        self._actions = None
        observation = self._copy(out.observation)
        infos = out.info_dicts()
        done = out.done
        for info, truncated, terminated in zip(infos, out.truncated.tolist(), out.terminated.tolist(), strict=True):
            info["TimeLimit.truncated"] = truncated and not terminated
        ended = np.flatnonzero(done)
        if len(ended):
            for i in ended.tolist():
                infos[i]["terminal_observation"] = _row(observation, i)
            fresh, reset_infos = self.views.reset(ended)
            for j, i in enumerate(ended.tolist()):
                self.reset_infos[i] = reset_infos[j]
            _put_rows(observation, ended, fresh)
        return observation, out.reward.astype(np.float32), done, infos

    def close(self) -> None:
        self.views.close()

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        return [getattr(self._attr_owner(attr_name, env), attr_name) for env in self._targets(indices)]

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        """Set ``attr_name`` on the bare envs of ``indices``. The rows step as one task: a setting the batch reads
        (``reward_type``, ``subgoal_bonus``) is set on every env or on none, and one fixed when the envs are made
        (``success_threshold``, ...) is refused; each env checks the value it is given."""
        if attr_name in FIXED_AT_MAKE:
            raise InvalidArgumentError(
                f"{attr_name} is fixed when the envs are made; make them with it: "
                f"make_vec_env({str(self.key)!r}, {self.num_envs}, {attr_name}=...)"
            )
        targets = self._targets(indices)
        if attr_name in SHARED_BY_ROWS and len(targets) != self.num_envs:
            raise InvalidArgumentError(
                f"the {self.num_envs} envs of a SeqReachVecEnv step as one task, so {attr_name} is set on all of "
                f"them (indices=None), not on {len(targets)}"
            )
        for env in targets:
            setattr(env, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list[Any]:
        return [getattr(env, method_name)(*method_args, **method_kwargs) for env in self._targets(indices)]

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False for _ in self._targets(indices)]

    # -------------------------------------------------------------- helpers
    def _targets(self, indices) -> list:
        return [self.envs[i] for i in self._get_indices(indices)]

    def _attr_owner(self, attr_name: str, env):
        """The object ``get_attr`` reads: the view where the view itself defines the attribute (its spaces, its
        ``layout``, its coding), else the bare env. The plans' pointers are per row, in ``views.plan``."""
        view = self.views.view
        if (
            view is not None
            and attr_name != "plan"
            and (attr_name in vars(view) or any(attr_name in vars(c) for c in type(view).__mro__))
        ):
            return view
        if not hasattr(env, attr_name):
            raise AttributeError(f"{type(env).__name__} of {self.key} has no attribute {attr_name!r}")
        return env

    def get_images(self) -> Sequence[np.ndarray | None]:
        if self.render_mode != "rgb_array":
            warnings.warn(f"the render mode is {self.render_mode!r}; images need render_mode='rgb_array'", stacklevel=2)
            return [None for _ in self.envs]
        return [env.render() for env in self.envs]

    @staticmethod
    def _copy(observation):
        if isinstance(observation, dict):
            return {k: v.copy() for k, v in observation.items()}
        return observation.copy()

    def _warn_on_stock_lstm(self) -> None:
        """Warn once when sb3-contrib's RecurrentPPO resets this env with its stock LSTM policy.

        Its LSTM pass steps one timestep at a time whenever an episode starts
        in a training batch, which with episodes of 90 K steps is nearly every
        batch; :class:`policies.recurrent.LSTMSequencePolicy` computes the same
        function in one call. The algorithm is found among the callers of
        ``reset`` (SB3 resets its env in ``learn``); nothing is imported here.
        """
        if self._warned_recurrent or "sb3_contrib" not in sys.modules:
            return
        from sb3_contrib import RecurrentPPO  # lazy: loads sb3-contrib
        from sb3_contrib.common.recurrent.policies import RecurrentActorCriticPolicy  # lazy: loads sb3-contrib

        frame = sys._getframe(1)
        for _ in range(12):
            if frame is None:
                return
            model = frame.f_locals.get("self")
            if isinstance(model, RecurrentPPO) and getattr(model, "policy", None) is not None:
                if type(model.policy)._process_sequence is RecurrentActorCriticPolicy._process_sequence:
                    self._warned_recurrent = True
                    warnings.warn(
                        f"RecurrentPPO with sb3-contrib's stock {type(model.policy).__name__} steps its LSTM one "
                        f"timestep at a time in most training batches on {self.key} (episodes of 90 K steps), "
                        "several times slower per env step; policies.recurrent.LSTMSequencePolicy is the same "
                        "network with a one-call pass: RecurrentPPO(LSTMSequencePolicy, venv, ...), or "
                        "policies.recurrent_ppo(venv, ...)",
                        stacklevel=2,
                    )
                return
            frame = frame.f_back


def _row(observation, i: int):
    return {k: v[i].copy() for k, v in observation.items()} if isinstance(observation, dict) else observation[i].copy()


def _put_rows(observation, rows: np.ndarray, fresh) -> None:
    if isinstance(observation, dict):
        for k in observation:
            observation[k][rows] = fresh[k]
    else:
        observation[rows] = fresh


def make_vec_env(
    key: TaskKey | str, n_envs: int = 4, *, seed: int | None = None, monitor: bool = True, **env_kwargs
) -> VecEnv:
    """``n_envs`` envs of ``key`` as an SB3 vector env: :class:`SeqReachVecEnv` where the task batches, else a
    ``DummyVecEnv`` of ``gym.make`` envs (the mobile-body families).

    Args:
        key: A :class:`TaskKey` or an env id, e.g. ``"SeqReach-panda-K2-Hint-v0"`` (a depth-free id with
            ``depth=``, as ``gym.make`` takes it).
        n_envs: How many envs.
        seed: Env ``i`` is reset with ``seed + i`` at the first reset, as SB3's ``make_vec_env`` seeds;
            None leaves them unseeded.
        monitor: Wrap in ``VecMonitor``, so SB3 logs episode returns and lengths (``ep_rew_mean``),
            as SB3's ``make_vec_env`` does with its per-env ``Monitor``.
        **env_kwargs: The envs' keywords, as for ``seqreach_gym.make``.
    """
    key, env_kwargs = TaskKey.resolve(key, env_kwargs)
    if isinstance(n_envs, bool) or not isinstance(n_envs, (int, np.integer)) or n_envs < 1:
        raise InvalidArgumentError(f"n_envs must be an int >= 1, got {n_envs!r}")
    if seed is not None:
        seed = check_seed(seed)  # the check evaluate makes: an int >= 0 (NumPy's too), never a bool or a string
    if batchable(key, env_kwargs):
        venv: VecEnv = SeqReachVecEnv(key, int(n_envs), **env_kwargs)
    else:
        venv = DummyVecEnv([lambda: make(key, **env_kwargs) for _ in range(int(n_envs))])
    if seed is not None:
        venv.seed(seed)
    return VecMonitor(venv) if monitor else venv


__all__ = ["SeqReachVecEnv", "make_vec_env"]
