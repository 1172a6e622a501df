"""Gymnasium ids for every arm of the arm table and every depth, made in one loop."""

from __future__ import annotations

from seqreach_gym.arms import ARMS

REGISTERED_DEPTHS: tuple[int, ...] = (1, 2, 3, 4)
ENV_ENTRY_POINT = "seqreach_gym.env:SeqReachEnv"


def env_id(arm: str, depth: int) -> str:
    """The id of the bare task, e.g. ``SeqReach-panda-K3-v0``."""
    return f"SeqReach-{arm}-K{depth}-v0"


def base_env_ids() -> list[str]:
    """Every bare-task id: arms x depths."""
    return [env_id(arm, depth) for arm in ARMS for depth in REGISTERED_DEPTHS]


def register_envs() -> None:
    """Registers every id once; safe to call again (Gymnasium's plugin hook and ``import`` both do)."""
    # Imported here, and only the registry module: Gymnasium's plugin hook calls this while
    # ``import gymnasium`` is still running, possibly from inside ``import seqreach_gym``.
    from gymnasium.envs.registration import register, registry

    for arm in ARMS:
        for depth in REGISTERED_DEPTHS:
            name = env_id(arm, depth)
            if name not in registry:
                # The env truncates itself at 90 K steps, so no TimeLimit is stacked on top.
                register(id=name, entry_point=ENV_ENTRY_POINT, kwargs={"arm": arm, "depth": depth})
