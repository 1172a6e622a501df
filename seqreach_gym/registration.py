"""Gymnasium ids for every arm of the arm table, depth and agent wrapper, made in one loop."""

from __future__ import annotations

from seqreach_gym.arms import ARMS

REGISTERED_DEPTHS: tuple[int, ...] = (1, 2, 3, 4)
ENV_ENTRY_POINT = "seqreach_gym.env:SeqReachGoalEnv"
WRAPPED_ENTRY_POINT = "wrappers.table:make_wrapped_env"


def env_id(arm: str, depth: int, wrapper: str | None = None) -> str:
    """The id of the bare task (``SeqReach-panda-K3-v0``) or of an agent's view (``...-K3-NoHint-v0``)."""
    return f"SeqReach-{arm}-K{depth}-v0" if wrapper is None else f"SeqReach-{arm}-K{depth}-{wrapper}-v0"


def base_env_ids() -> list[str]:
    """Every bare-task id: arms x depths."""
    return [env_id(arm, depth) for arm in ARMS for depth in REGISTERED_DEPTHS]


def wrapped_env_ids() -> list[str]:
    """Every agent-view id: arms x depths x wrappers."""
    from wrappers.table import WRAPPERS

    return [env_id(arm, depth, w) for arm in ARMS for depth in REGISTERED_DEPTHS for w in WRAPPERS]


def register_envs() -> None:
    """Registers every id once; safe to call again (Gymnasium's plugin hook and ``import`` both do)."""
    # Imported here, and only the registry module: Gymnasium's plugin hook calls this while
    # ``import gymnasium`` is still running, possibly from inside ``import seqreach_gym``.
    from gymnasium.envs.registration import register, registry

    from wrappers.table import WRAPPERS

    # The env truncates itself at 90 K steps, so no TimeLimit is stacked on top.
    for arm in ARMS:
        for depth in REGISTERED_DEPTHS:
            task = {"arm": arm, "depth": depth}
            for wrapper in (None, *WRAPPERS):
                name = env_id(arm, depth, wrapper)
                if name in registry:
                    continue
                if wrapper is None:
                    register(id=name, entry_point=ENV_ENTRY_POINT, kwargs=task)
                else:
                    register(id=name, entry_point=WRAPPED_ENTRY_POINT, kwargs={**task, "wrapper": wrapper})


def parse_env_id(name: str) -> tuple[str, int, str | None]:
    """``(arm, depth, wrapper or None)`` of a registered SeqReach id."""
    from gymnasium.envs.registration import registry

    spec = registry.get(name)
    if spec is None or not name.startswith("SeqReach-"):
        raise KeyError(f"{name!r} is not a registered SeqReach id (e.g. {env_id('panda', 3, 'NoHint')!r})")
    kwargs = spec.kwargs
    return kwargs["arm"], int(kwargs["depth"]), kwargs.get("wrapper")
