"""Failure attribution on the symbolic interface (paper §4.8, Table 5): episodes, baselines, features, classifier.

What a monitor of the interface sees, step by step: the plan's pointer and the
distance from the body's achieved point to the plan's active target. Features
say how that progress diverges from a *nominal baseline* calibrated on the same
body's successful, fault-free episodes (its typical time per subgoal, starting
distance, approach speed and step-to-step jitter). Recalibrating that baseline
is the only per-body step when a classifier moves to another body.

* Divergence features (time and progress): episode length and per-subgoal time
  against the baseline, approach rate, largest single-step setback, jitter,
  the fraction of steps moving away.
* Interface features (pointer events): advances per subgoal, advances made far
  from the target, the longest stall beside a target without an advance, the
  closest the body got to a target it never reached.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from seqreach_gym.errors import InvalidArgumentError
from seqreach_gym.keys import TaskKey
from seqreach_gym.registration import make
from wrappers.faults import CLASSES, Fault, FaultInjection

TRIVIAL = ("length", "success")
DIVERGENCE = ("length_ratio", "time_z", "approach_rate", "setback", "jitter", "away_fraction")
INTERFACE = ("advances", "far_advances", "near_stall", "closest_miss")
FULL = (*DIVERGENCE, *INTERFACE)


@dataclass(frozen=True)
class Episode:
    """The monitor's record of one episode: per-step pointer and distance, its outcome, and its fault's class."""

    pointer: np.ndarray
    distance: np.ndarray
    success: bool
    threshold: float
    depth: int
    label: str  # a class of wrappers.faults.CLASSES, or "nominal"
    variant: str = ""

    def to_dict(self) -> dict:
        return {**asdict(self), "pointer": self.pointer.tolist(), "distance": self.distance.tolist()}

    @classmethod
    def from_dict(cls, data: dict) -> Episode:
        return cls(**{**data, "pointer": np.asarray(data["pointer"]), "distance": np.asarray(data["distance"])})


@dataclass(frozen=True)
class NominalBaseline:
    """A body's fault-free behaviour on the interface: the scale every divergence is measured against."""

    steps_per_subgoal: float
    start_distance: float
    approach_rate: float  # distance closed per step while approaching
    jitter: float  # median |second difference| of the distance

    @classmethod
    def fit(cls, episodes: list[Episode]) -> NominalBaseline:
        nominal = [e for e in episodes if e.label == "nominal" and e.success]
        if not nominal:
            raise InvalidArgumentError("a baseline needs successful nominal episodes")
        steps = [len(e.distance) / e.depth for e in nominal]
        starts = [e.distance[0] for e in nominal]
        rates = [np.median(np.clip(-np.diff(e.distance), 0, None)) for e in nominal]
        jitter = [np.median(np.abs(np.diff(e.distance, 2))) if len(e.distance) > 2 else 0.0 for e in nominal]
        return cls(
            float(np.median(steps)),
            float(np.median(starts)),
            float(max(np.median(rates), 1e-6)),
            float(max(np.median(jitter), 1e-6)),
        )


def features(episode: Episode, baseline: NominalBaseline) -> dict[str, float]:
    """Every feature of one episode, against ``baseline``."""
    d, ptr, r = episode.distance, episode.pointer, episode.threshold
    step = np.diff(np.concatenate(([d[0]], d)))
    advances = np.flatnonzero(np.diff(ptr) > 0)
    before_advance = d[advances] if len(advances) else np.array([])
    segments = np.split(np.arange(len(d)), advances + 1)
    times = [len(s) for s in segments]
    near = d < 1.5 * r
    stall = longest = 0
    for i in range(len(d)):
        stall = stall + 1 if near[i] and i not in set(advances) else 0
        longest = max(longest, stall)
    unreached = [
        d[s].min()
        for s, i in zip(segments, range(len(segments)), strict=True)
        if i == len(segments) - 1 and not episode.success
    ]
    return {
        "length": float(len(d)),
        "success": float(episode.success),
        "length_ratio": len(d) / (episode.depth * baseline.steps_per_subgoal),
        "time_z": (max(times) - baseline.steps_per_subgoal) / baseline.steps_per_subgoal,
        "approach_rate": float(np.median(np.clip(-step, 0, None))) / baseline.approach_rate,
        "setback": float(step.max()) / baseline.approach_rate,
        "jitter": float(np.median(np.abs(np.diff(d, 2)))) / baseline.jitter if len(d) > 2 else 0.0,
        "away_fraction": float(np.mean(step > 0)),
        "advances": len(advances) / episode.depth,
        "far_advances": float(np.sum(before_advance > 2 * r)) / episode.depth,
        "near_stall": longest / baseline.steps_per_subgoal,
        "closest_miss": (float(min(unreached)) / r) if unreached else 0.0,
    }


def feature_matrix(episodes: list[Episode], baseline: NominalBaseline, names: tuple[str, ...]) -> np.ndarray:
    return np.array([[features(e, baseline)[n] for n in names] for e in episodes], dtype=np.float64)


def record_episode(env, agent, seed: int, fault: Fault | None) -> Episode:
    """Run one episode of ``agent`` in ``env`` (a plan view) with ``fault`` injected; the monitor's record of it."""
    env = FaultInjection(env, fault)
    obs, info = env.reset(seed=seed)
    pointer, distance = [info["monitor"]["pointer"]], [info["monitor"]["distance"]]
    done = False
    while not done:
        action, _ = agent.predict(obs, deterministic=True)
        obs, _, terminated, truncated, info = env.step(action)
        pointer.append(info["monitor"]["pointer"])
        distance.append(info["monitor"]["distance"])
        done = terminated or truncated
    return Episode(
        np.asarray(pointer),
        np.asarray(distance),
        bool(info["is_success"]),
        float(env.view.success_threshold),
        env.unwrapped.depth,
        "nominal" if fault is None else fault.kind,
        "" if fault is None else fault.variant,
    )


def record_episodes(make_env, agent, *, n_per_class: int, n_nominal: int, seed: int, body: str) -> list[Episode]:
    """``n_nominal`` fault-free episodes and ``n_per_class`` of each fault class, each with its own seed and fault."""
    rng = np.random.default_rng(seed)
    env = make_env()
    horizon = max(3, int(env.unwrapped.max_episode_steps * 0.3))
    out = [record_episode(env, agent, int(rng.integers(2**31)), None) for _ in range(n_nominal)]
    for kind in CLASSES:
        for _ in range(n_per_class):
            out.append(
                record_episode(env, agent, int(rng.integers(2**31)), Fault.draw(kind, rng, body=body, horizon=horizon))
            )
    env.close()
    return out


def make_plan_env(key: TaskKey):
    """A plan view of ``key`` (AgentPointer), for diagnosis episodes."""
    return lambda: make(key)
