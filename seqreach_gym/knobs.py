"""Every knob of the suite in one table: the environment variables it reads and the constants a user may tune.

Each row names where the knob lives (the module attribute that holds it, or the
function that reads the variable), its default and what it changes. ``docs/knobs.md``
is generated from :data:`KNOBS` (:func:`knobs_markdown`), and a test checks the
table against the code: every variable the packages read is here, every
constant here exists with the default the row states, and the trainers' keyword
defaults agree with :class:`policies.config.AgentConfig`.

Per-agent training settings are :class:`policies.config.AgentConfig`'s fields and
per-run scale is :class:`benchmarks.profiles.Profile`'s (each field a
``benchmarks/run.py`` flag); both are documented where they are defined, so the
table points at them instead of repeating them.

This module imports nothing of the suite, so it is safe to read from anywhere.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Knob:
    """One knob.

    Attributes:
        name: The variable's or the constant's name.
        kind: ``"environment"`` (read from ``os.environ``), ``"constant"`` (a module attribute) or
            ``"settings"`` (a dataclass of settings documented where it is defined).
        where: ``module:attribute`` of the constant or dataclass, or ``module:function`` that reads the variable.
        default: The default as text (for a constant, its ``repr``).
        meaning: What it changes, and who should change it.
    """

    name: str
    kind: str
    where: str
    default: str
    meaning: str


KINDS = ("environment", "constant", "settings")

KNOBS: tuple[Knob, ...] = (
    # --- environment variables
    Knob(
        "MENAGERIE_ROOT",
        "environment",
        "seqreach_gym.models:_where",
        "unset (mujoco-menagerie's download cache)",
        "A folder of Menagerie robots (`<robot>/<entry>.xml`) to load the models from, offline.",
    ),
    Knob(
        "MUJOCO_GL",
        "environment",
        "seqreach_gym.subgoal_env:SubgoalEnv.render",
        "`egl` when headless, else MuJoCo's",
        "MuJoCo's OpenGL backend; an `rgb_array` render with no display sets `egl` for the process.",
    ),
    Knob(
        "SEQREACH_PROGRESS",
        "environment",
        "policies.progress:bar",
        "unset (bars on a terminal only)",
        "`0`, `off`, `false` or `no` hides every progress bar whose caller passed `progress=None`; "
        "the benchmark's workers set it.",
    ),
    Knob(
        "SEQREACH_RESUME_EVERY_S",
        "environment",
        "policies.config:resume_interval",
        "`60` (DEFAULT_EVERY_S)",
        "Seconds between a training's resume saves (`0`: after every epoch).",
    ),
    Knob(
        "SEQREACH_GROUP_MIN",
        "environment",
        "policies.config:group_min",
        "`8` (GROUP_MIN)",
        "The fewest BC trainings of one shape `benchmarks/run.py` trains as one stack (`policies.bc_group`); "
        "each model is bit for bit what it gets alone, so this changes speed only.",
    ),
    # --- tunable constants
    Knob(
        "GROUP_SIZE",
        "constant",
        "policies.config:GROUP_SIZE",
        "8",
        "The most BC models one stack trains (`policies.bc.train_bc_group`, the runner's training groups).",
    ),
    Knob(
        "GROUP_MIN",
        "constant",
        "policies.config:GROUP_MIN",
        "8",
        "The smallest training group the runner stacks when SEQREACH_GROUP_MIN is unset.",
    ),
    Knob(
        "DEFAULT_EVERY_S",
        "constant",
        "policies.config:DEFAULT_EVERY_S",
        "60.0",
        "The resume interval when SEQREACH_RESUME_EVERY_S is unset.",
    ),
    Knob(
        "ADAM_FOREACH",
        "constant",
        "policies.bc:ADAM_FOREACH",
        "True",
        "Adam's multi-tensor update in every BC trainer; bit-identical weights on CPU, fewer dispatches.",
    ),
    Knob(
        "SEQREACH_MATH",
        "environment",
        "policies.compute:math_path",
        "avx2 in benchmark processes and tests; unset elsewhere",
        "`avx2` pins torch's math path (MKL_CBWR=AVX2, ATEN_CPU_CAPABILITY=avx2, ONEDNN_MAX_CPU_ISA=AVX2, one "
        "thread) so that any AVX2 host trains the same bits; `native` leaves the libraries' own choice. In a user's "
        "script, train_bc and evaluate pin it when set; run.py, its workers and Ray tasks always compute on it.",
    ),
    Knob(
        "SEQREACH_COMMIT",
        "environment",
        "benchmarks.provenance:commit",
        "unset (the checkout's HEAD, +dirty if tracked files differ)",
        "the commit each cell records as its provenance; run.py sets it for its workers and Ray tasks.",
    ),
    Knob(
        "RL_TORCH_THREADS",
        "constant",
        "policies.compute:RL_TORCH_THREADS",
        "1",
        "torch threads the RL constructors (make_learner, recurrent_ppo, to_ppo, to_recurrent_ppo) set for the "
        "process; their torch_threads=None keeps the process's own.",
    ),
    Knob(
        "MAX_SIDE_BY_SIDE",
        "constant",
        "policies.evaluation:MAX_SIDE_BY_SIDE",
        "64",
        "Evaluation episodes stepped together as one batch; more run in further batches.",
    ),
    Knob(
        "POOLED_TASKS",
        "constant",
        "policies.evaluation:POOLED_TASKS",
        "3",
        "How many recent (task, kwargs) keep their evaluation envs built for the next evaluation.",
    ),
    Knob(
        "MAX_ATTEMPTS_PER_DEMO",
        "constant",
        "policies.demos:MAX_ATTEMPTS_PER_DEMO",
        "100",
        "Expert episodes tried per successful demonstration before collection gives up.",
    ),
    Knob(
        "STALE_FOREIGN_S",
        "constant",
        "policies.io:STALE_FOREIGN_S",
        "86400",
        "Age after which another host's temporary file (a shared filesystem) is swept as stale.",
    ),
    Knob(
        "MAX_WIDTH",
        "constant",
        "policies.config:MAX_WIDTH",
        "8192",
        "The widest layer an AgentConfig (and so a checkpoint) may declare.",
    ),
    Knob(
        "MAX_LAYERS",
        "constant",
        "policies.config:MAX_LAYERS",
        "16",
        "Trunk and critic layers an AgentConfig may declare, together.",
    ),
    Knob(
        "STEPS_PER_SUBGOAL",
        "constant",
        "seqreach_gym.keys:STEPS_PER_SUBGOAL",
        "90",
        "SeqReach's time budget per subgoal: a depth-K id's TimeLimit is 90 K steps.",
    ),
    Knob("MAX_DEPTH", "constant", "seqreach_gym.keys:MAX_DEPTH", "64", "The deepest task an id or a TaskKey may name."),
    Knob(
        "DEFAULT_SUCCESS_THRESHOLD",
        "constant",
        "seqreach_gym.env:DEFAULT_SUCCESS_THRESHOLD",
        "0.05",
        "Metres within which a subgoal counts as reached (the env's `success_threshold` default).",
    ),
    Knob(
        "MAX_JOINT_DELTA",
        "constant",
        "seqreach_gym.env:MAX_JOINT_DELTA",
        "0.5",
        "The largest `max_joint_delta` (rad a control step) an env accepts; beyond it the servos go unstable.",
    ),
    Knob(
        "MAX_CONTROL_DT",
        "constant",
        "seqreach_gym.env:MAX_CONTROL_DT",
        "1.0",
        "The longest control step (s) an env accepts.",
    ),
    Knob(
        "EVAL_SEED_BASE",
        "constant",
        "benchmarks.experiments.base:EVAL_SEED_BASE",
        "1000000",
        "First reset seed of the held-out evaluation episodes (the paper protocol: changing it changes every result).",
    ),
    Knob(
        "VAL_SEED_BASE",
        "constant",
        "benchmarks.experiments.base:VAL_SEED_BASE",
        "2000000",
        "First reset seed of the validation episodes that select recurrent checkpoints.",
    ),
    Knob(
        "RL_VAL_SEED",
        "constant",
        "benchmarks.experiments.rl:RL_VAL_SEED",
        "2000007",
        "Reset seed of the validation episodes of every RL learning curve and of the RL search.",
    ),
    Knob(
        "N_BOOTSTRAP",
        "constant",
        "benchmarks.stats:N_BOOTSTRAP",
        "10000",
        "Bootstrap resamples behind every confidence interval of the report.",
    ),
    Knob(
        "CONFIDENCE",
        "constant",
        "benchmarks.stats:CONFIDENCE",
        "0.95",
        "Level of every confidence interval of the report.",
    ),
    Knob(
        "MIN_GATE_UNITS",
        "constant",
        "benchmarks.stats:MIN_GATE_UNITS",
        "3",
        "Fewest paired units (arms, seeds) a gate row needs before it can pass.",
    ),
    Knob(
        "TUNED_GRID",
        "constant",
        "benchmarks.profiles:TUNED_GRID",
        "{'hidden_sizes': (128, 256, 512), 'lrs': (0.001, 0.0003), 'epochs': 300, 'val_episodes': 60}",
        "The tuned GRU's grid (it contains the matched GRU's configuration) and its validation episodes; "
        "`--tune-grid HIDDEN,..:LR,..:EPOCHS[:VAL_EPISODES]` overrides it for a run.",
    ),
    # --- settings documented where they are defined
    Knob(
        "AgentConfig",
        "settings",
        "policies.config:AgentConfig",
        "AgentConfig()",
        "Architecture, optimizer, batch size and epoch budget shared by every BC agent; the trainers' "
        "keyword defaults (`train_recurrent_bc`'s `hidden_size`, `lr`, `epochs`) are its defaults.",
    ),
    Knob(
        "Profile",
        "settings",
        "benchmarks.profiles:Profile",
        "the `quick` profile",
        "A run's scale (arms, depths, seeds, demos, episodes, budgets, RL steps); every field is a run.py flag.",
    ),
)


def knob(name: str) -> Knob:
    """The row of ``name``; :class:`KeyError` naming the known ones if there is none."""
    for row in KNOBS:
        if row.name == name:
            return row
    raise KeyError(f"no knob named {name!r}; known: {', '.join(k.name for k in KNOBS)}")


def knobs_markdown() -> str:
    """``docs/knobs.md``: the table, grouped by kind."""
    titles = {"environment": "Environment variables", "constant": "Constants", "settings": "Settings dataclasses"}
    lines = [
        "# Knobs",
        "",
        "Generated from `seqreach_gym/knobs.py` (`python -m seqreach_gym.knobs > docs/knobs.md`); "
        "a test keeps it and the code in step.",
    ]
    for kind in KINDS:
        lines += ["", f"## {titles[kind]}", "", "| name | where | default | what it changes |", "|---|---|---|---|"]
        lines += [f"| `{k.name}` | `{k.where}` | {k.default} | {k.meaning} |" for k in KNOBS if k.kind == kind]
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    print(knobs_markdown(), end="")


__all__ = ["KNOBS", "Knob", "knob", "knobs_markdown"]
