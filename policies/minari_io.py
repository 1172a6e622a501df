"""Demonstrations as Minari datasets, where offline-RL users look for them (the ``minari`` extra).

:func:`export_minari` records the same successful expert episodes
:func:`policies.demos.collect_demos` gives (the stream's first ``n``
successes), replaying each episode's seed and actions through Minari's
``DataCollector``, so the dataset's observations, actions and episode
boundaries are exactly the demos'. The env spec is recorded, so
``minari.load_dataset(id).recover_environment()`` makes the SeqReach env again.
:func:`load_minari` reads a dataset back into imitation ``Trajectory`` objects
for :func:`policies.train_bc`. Writing needs ``pip install -e ".[minari]"``
(Minari's ``create`` extra pulls in JAX); datasets go where Minari's
``MINARI_DATASETS_PATH`` says.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from policies._imitation import DictObs, Trajectory
from policies.demos import KEPT_INFO_KEYS, collect_indexed_demos, episode_seed
from seqreach_gym.errors import InvalidArgumentError, SeqReachError
from seqreach_gym.keys import TaskKey
from seqreach_gym.registration import make


def _kept_infos_callback():
    from minari import StepDataCallback  # lazy: loads Minari (an extra)

    class KeptInfos(StepDataCallback):
        """Only the small per-step infos the demos keep (the pointer and the env's active index)."""

        def __call__(self, env, obs, info, action=None, rew=None, terminated=None, truncated=None):
            kept = {k: np.int64(info[k]) for k in KEPT_INFO_KEYS if k in info}
            return super().__call__(
                env, obs=obs, info=kept, action=action, rew=rew, terminated=terminated, truncated=truncated
            )

    return KeptInfos


def check_export(dataset_id: str, n_episodes: int) -> None:
    """:class:`InvalidArgumentError` unless ``dataset_id`` is a well-formed Minari id of no local dataset yet and
    ``n_episodes`` an int >= 1."""
    import minari  # lazy: loads Minari (an extra)
    from minari.dataset.minari_dataset import parse_dataset_id  # lazy: loads Minari (an extra)

    if isinstance(n_episodes, bool) or not isinstance(n_episodes, int) or n_episodes < 1:
        raise InvalidArgumentError(f"n_episodes (--n) must be an int >= 1, got {n_episodes!r}")
    try:
        parse_dataset_id(dataset_id)
    except (ValueError, TypeError):  # malformed, or no -v<version> (minari then fails on int(None))
        raise InvalidArgumentError(
            f"dataset_id {dataset_id!r} is not a Minari id of the form (namespace/)name-v<version>, "
            "e.g. seqreach/panda-K3-NoHint-v0"
        ) from None
    if dataset_id in minari.list_local_datasets():
        raise InvalidArgumentError(
            f"dataset_id {dataset_id!r} already exists locally; choose another id or remove it "
            f"with minari.delete_dataset({dataset_id!r})"
        )


def export_minari(
    key: TaskKey | str,
    n_episodes: int,
    *,
    seed: int,
    dataset_id: str,
    description: str | None = None,
    code_permalink: str | None = None,
    author_email: str | None = None,
):
    """Write ``n_episodes`` expert demos of ``key`` as the Minari dataset ``dataset_id``; returns it.

    ``code_permalink`` and ``author_email`` go into the dataset's metadata only when given.

    The id and the count are checked before any episode is collected.
    """
    from minari import DataCollector  # lazy: loads Minari (an extra)

    key = TaskKey.coerce(key)
    check_export(dataset_id, n_episodes)
    indexed = collect_indexed_demos(key, n_episodes, seed=seed)
    base = make(key)
    env = DataCollector(base, step_data_callback=_kept_infos_callback(), record_infos=True)
    for index, traj in indexed:
        env.reset(seed=episode_seed(seed, index))
        for action in traj.acts:
            env.step(action)
    dataset = env.create_dataset(
        dataset_id=dataset_id,
        eval_env=base.spec,  # evaluation is on the same task
        algorithm_name="SeqReach DLS expert (successful episodes only)",
        author="SeqReach",
        author_email=author_email,  # none unless given: the suite knows no address or public URL of its own
        code_permalink=code_permalink,
        description=description or f"{n_episodes} successful expert demonstrations of {key} (demo stream seed {seed}).",
    )
    env.close()
    return dataset


def load_minari(dataset_id: str) -> list[Trajectory]:
    """The episodes of a Minari dataset as imitation ``Trajectory`` objects (per-step infos kept)."""
    import minari  # lazy: loads Minari (an extra)

    out = []
    for episode in minari.load_dataset(dataset_id).iterate_episodes():
        obs = episode.observations
        obs = DictObs({k: np.asarray(v) for k, v in obs.items()}) if isinstance(obs, dict) else np.asarray(obs)
        n = len(episode.actions)
        infos = episode.infos or {}
        columns = {k: np.asarray(infos[k])[1:] for k in KEPT_INFO_KEYS if k in infos}  # [0] is the reset's info
        rows = np.array([{k: int(v[t]) for k, v in columns.items()} for t in range(n)]) if columns else None
        out.append(
            Trajectory(obs=obs, acts=np.asarray(episode.actions), infos=rows, terminal=bool(episode.terminations[-1]))
        )
    return out


def main(argv: list[str] | None = None) -> int:
    """``python -m policies.demos export --env-id ID --n N --dataset-id NS/NAME-v0 [--seed S]``: a Minari dataset."""

    parser = argparse.ArgumentParser(prog="python -m policies.demos", description="Export expert demonstrations.")
    commands = parser.add_subparsers(dest="command", required=True)
    export = commands.add_parser("export", help="write demos as a Minari dataset (needs the minari extra)")
    export.add_argument("--env-id", required=True, help="a SeqReach id, e.g. SeqReach-panda-K3-NoHint-v0")
    export.add_argument("--n", type=int, default=100, help="successful episodes to keep")
    export.add_argument("--seed", type=int, default=0, help="the demonstration stream's seed")
    export.add_argument(
        "--dataset-id", required=True, help="e.g. seqreach/panda-K3-NoHint-v0 (written where MINARI_DATASETS_PATH says)"
    )
    args = parser.parse_args(argv)
    try:
        dataset = export_minari(args.env_id, args.n, seed=args.seed, dataset_id=args.dataset_id)
    except ImportError as exc:
        print(
            f'error: exporting needs Minari with its create and hdf5 extras: pip install -e ".[minari]" ({exc})',
            file=sys.stderr,
        )
        return 2
    except SeqReachError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {args.dataset_id}: {dataset.total_episodes} episodes, {dataset.total_steps} steps")
    return 0


if __name__ == "__main__":
    sys.exit(main())
