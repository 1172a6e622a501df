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

import numpy as np
from imitation.data.types import DictObs, Trajectory

from policies.demos import KEPT_INFO_KEYS, collect_indexed_demos, episode_seed
from seqreach_gym.keys import TaskKey
from seqreach_gym.registration import make

REPOSITORY = "https://github.com/seqreach/seqreach-gym"


def _kept_infos_callback():
    from minari import StepDataCallback

    class KeptInfos(StepDataCallback):
        """Only the small per-step infos the demos keep (the pointer and the env's active index)."""

        def __call__(self, env, obs, info, action=None, rew=None, terminated=None, truncated=None):
            kept = {k: np.int64(info[k]) for k in KEPT_INFO_KEYS if k in info}
            return super().__call__(env, obs=obs, info=kept, action=action, rew=rew, terminated=terminated, truncated=truncated)

    return KeptInfos


def export_minari(key: TaskKey | str, n_episodes: int, *, seed: int, dataset_id: str, description: str | None = None):
    """Write ``n_episodes`` expert demos of ``key`` as the Minari dataset ``dataset_id``; returns it."""
    from minari import DataCollector

    key = TaskKey.coerce(key)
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
        author_email=f"{REPOSITORY}/issues",
        code_permalink=REPOSITORY,
        description=description or f"{n_episodes} successful expert demonstrations of {key} (demo stream seed {seed}).",
    )
    env.close()
    return dataset


def load_minari(dataset_id: str) -> list[Trajectory]:
    """The episodes of a Minari dataset as imitation ``Trajectory`` objects (per-step infos kept)."""
    import minari

    out = []
    for episode in minari.load_dataset(dataset_id).iterate_episodes():
        obs = episode.observations
        obs = DictObs({k: np.asarray(v) for k, v in obs.items()}) if isinstance(obs, dict) else np.asarray(obs)
        n = len(episode.actions)
        infos = episode.infos or {}
        columns = {k: np.asarray(infos[k])[1:] for k in KEPT_INFO_KEYS if k in infos}  # [0] is the reset's info
        rows = np.array([{k: int(v[t]) for k, v in columns.items()} for t in range(n)]) if columns else None
        out.append(Trajectory(obs=obs, acts=np.asarray(episode.actions), infos=rows, terminal=bool(episode.terminations[-1])))
    return out
