"""Many BC trainings in one stack (policies.bc_group): each model bit for bit what training it alone gives."""

import functools
import json
import os
import signal
import subprocess
import time

import pytest
import torch as th
from runs import ROOT, SMALL, benchmark_command, run_benchmark

from policies import AgentConfig, collect_demos, save, train_bc
from policies.bc import train_bc_group
from policies.config import group_min
from policies.demos import view_demos
from seqreach_gym.errors import InvalidArgumentError
from seqreach_gym.keys import TaskKey

# few epochs, and a floor that gives the smallest datasets more passes: budgets of unequal length
CONFIG = AgentConfig(n_epochs=3, min_gradient_steps=8)


@functools.cache
def demos(arm: str, depth: int, view: str, n: int, seed: int):
    key = TaskKey(arm, depth, view)
    return tuple(view_demos(collect_demos(key.bare, n, seed=seed), key))


# seeds, arms of one joint count, dataset sizes (one under a minibatch: a shape of its own) and a plan-driven view
TRAININGS = [
    (TaskKey("panda", 2, "NoHint"), 12, 0),
    (TaskKey("panda", 2, "NoHint"), 12, 1),
    (TaskKey("kinova_gen3", 2, "NoHint"), 20, 0),
    (TaskKey("panda", 2, "NoHint"), 4, 2),
    (TaskKey("ur10e", 2, "NoHint"), 12, 0),
    (TaskKey("panda", 2, "AgentPointer"), 12, 0),
    (TaskKey("sawyer", 2, "AgentPointer"), 8, 1),
]


def _weights(agent) -> dict:
    return agent.policy.state_dict()


def test_a_group_gives_each_model_the_weights_it_gets_alone(tmp_path):
    given = [(key, demos(key.arm, key.depth, key.view, n, seed), seed) for key, n, seed in TRAININGS]
    finished = []
    grouped = train_bc_group(given, config=CONFIG, group_size=3, on_trained=lambda i, _: finished.append(i))
    assert sorted(finished) == list(range(len(given)))
    steps = set()
    for (key, data, seed), agent in zip(given, grouped, strict=True):
        alone = train_bc(key, data, seed=seed, config=CONFIG)
        assert agent.key == alone.key and agent.train_stats == alone.train_stats
        steps.add(agent.train_stats.n_gradient_steps)
        a, b = _weights(alone), _weights(agent)
        different = [name for name in a if not th.equal(a[name], b[name])]
        assert not different, (key, seed, different)
        save(alone, tmp_path / "alone.safetensors")
        save(agent, tmp_path / "grouped.safetensors")
        assert (tmp_path / "alone.safetensors").read_bytes() == (tmp_path / "grouped.safetensors").read_bytes()
    assert len(steps) > 1  # the members' budgets differ, so the stack shrank as they ended


def test_the_grouping_does_not_change_a_model():
    given = [(key, demos(key.arm, key.depth, key.view, n, seed), seed) for key, n, seed in TRAININGS[:4]]
    together = train_bc_group(given, config=CONFIG)
    one_by_one = train_bc_group(given, config=CONFIG, group_size=1)
    for a, b in zip(together, one_by_one, strict=True):
        assert all(th.equal(x, y) for x, y in zip(_weights(a).values(), _weights(b).values(), strict=True))


@pytest.mark.parametrize("group_size", [0, -1, 2.0, True])
def test_group_size_is_checked(group_size):
    with pytest.raises(InvalidArgumentError, match="group_size"):
        train_bc_group([], config=CONFIG, group_size=group_size)


def _cells(out):
    return {p.name: json.loads(p.read_text()) for p in sorted((out / "cells").glob("*.json"))}


# SMALL's flags, later ones winning: three arms (two of 7 joints, ur10e of 6), the budget sweep beside within and cross
GROUPED_RUN = [
    *SMALL,
    *("--experiments", "within,cross,budget", "--arms", "panda,kinova_gen3,ur10e"),
    *("--episodes", "3", "--demos", "4", "--budgets", "2,4", "--epochs", "2"),
]


def test_training_groups_stack_one_shape_and_leave_small_sets_to_their_cells():
    from benchmarks.experiments import EXPERIMENTS, grouped_work, make_cells, training_groups
    from benchmarks.profiles import PROFILES, profile_from_args
    from benchmarks.run import build_parser

    args = build_parser().parse_args(GROUPED_RUN)
    cells = make_cells(profile_from_args(PROFILES["quick"], args, tuple(EXPERIMENTS)))
    groups = training_groups(cells, size=3, minimum=2)
    assert groups
    for group in groups:
        shapes = {(t.key.view, t.key.depth, t.config, t.regime) for t in group.trainings}
        assert len(shapes) == 1 and 2 <= len(group.trainings) <= 3
        arms = {t.key.arm for t in group.trainings}
        assert arms <= {"panda", "kinova_gen3"} or arms == {"ur10e"}  # 7 joints, or ur10e's 6 (its budget sizes)
    trained = [t for g in groups for t in g.trainings]
    assert len(trained) == len(set(trained))  # cross's sources are within's trainings, listed once
    assert not training_groups(cells, size=16, minimum=8)  # two 7-joint arms: never 8 of a shape
    work = grouped_work(cells, size=3, minimum=2)
    assert work[: len(groups)] == groups and sorted(work[len(groups) :], key=str) == sorted(cells, key=str)


@pytest.mark.parametrize("value", ["1", "0", "two", "2.5", ""])
def test_the_group_minimum_is_checked(value, monkeypatch):
    monkeypatch.setenv("SEQREACH_GROUP_MIN", value)
    with pytest.raises(InvalidArgumentError, match="SEQREACH_GROUP_MIN"):
        group_min()


@pytest.mark.slow
def test_a_grouped_run_gives_the_cells_of_an_ungrouped_one_and_counts_its_cpu(tmp_path):
    """Grouped (two workers) and ungrouped (one worker) runs give the same episodes; each group's CPU lands in its
    cells (no share is left unclaimed), and a run killed while its groups train resumes to the same cells."""
    alone = run_benchmark(tmp_path / "alone", *GROUPED_RUN, "--workers", "1", timeout=600)
    assert alone.returncode == 0, alone.stderr[-2000:]
    grouped_out = tmp_path / "grouped"
    grouped = run_benchmark(grouped_out, *GROUPED_RUN, "--workers", "2", env={"SEQREACH_GROUP_MIN": "2"}, timeout=600)
    assert grouped.returncode == 0, grouped.stderr[-2000:]
    a, g = _cells(tmp_path / "alone"), _cells(grouped_out)
    assert a.keys() == g.keys() and all(a[k]["episodes"] == g[k]["episodes"] for k in a)
    assert all(g[k].get("train") == a[k].get("train") for k in a)
    assert not list((grouped_out / "cache").rglob("*.cpu.json"))  # every group share went to a cell
    spent = {k: r["cpu_seconds"] for k, r in g.items()}
    assert all(s > 0 for s in spent.values())

    killed_out = tmp_path / "killed"
    main = subprocess.Popen(
        benchmark_command(killed_out, *GROUPED_RUN, "--workers", "2"),
        cwd=ROOT,
        env={**os.environ, "SEQREACH_GROUP_MIN": "2"},
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    deadline = time.time() + 300
    while time.time() < deadline and not list((killed_out / "cache").rglob("models/*/*.safetensors")):
        time.sleep(0.05)
    main.send_signal(signal.SIGKILL)  # a group has saved a model or more, and its cells have not run
    main.wait(timeout=60)
    time.sleep(1)  # its workers die with it
    resumed = run_benchmark(killed_out, *GROUPED_RUN, "--workers", "2", env={"SEQREACH_GROUP_MIN": "2"}, timeout=600)
    assert resumed.returncode == 0, resumed.stderr[-2000:]
    k = _cells(killed_out)
    assert k.keys() == a.keys() and all(a[key]["episodes"] == k[key]["episodes"] for key in a)


def test_a_killed_group_resumes_each_model_to_the_weights_it_gets_alone(tmp_path, monkeypatch):
    monkeypatch.setenv("SEQREACH_RESUME_EVERY_S", "0")  # a point after every step
    given = [(key, demos(key.arm, key.depth, key.view, n, seed), seed) for key, n, seed in TRAININGS[:3]]
    files = [tmp_path / f"member{i}.pt" for i in range(len(given))]

    class Killed(Exception):
        pass

    def kill(i, agent):
        raise Killed  # as the first model ends: the others are mid-training, with their points saved

    with pytest.raises(Killed):
        train_bc_group(given, config=CONFIG, on_trained=kill, resume=files)
    assert all(f.is_file() for f in files)
    resumed = train_bc_group(given, config=CONFIG, resume=files)
    assert not any(f.is_file() for f in files)  # each deleted as its training ended
    for (key, data, seed), agent in zip(given, resumed, strict=True):
        alone = train_bc(key, data, seed=seed, config=CONFIG)
        a, b = _weights(alone), _weights(agent)
        assert all(th.equal(a[name], b[name]) for name in a), (key, seed)
