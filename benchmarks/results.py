"""Cell records indexed for the tables, and the formatting and plotting the experiments share.

Units are arms: each arm's value is its mean over seeds, and CIs bootstrap over arms.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Iterable, Sequence

import numpy as np

from benchmarks.stats import Estimate, bootstrap_mean_ci, paired_difference

POOLED = (2, 3, 4)  # the depths where a progress state matters


class Results:
    """Cell records indexed by (experiment, agent, depth, budget) -> {arm: [success per seed]}."""

    def __init__(self, records: list[dict]):
        self.records = records
        self.index: dict[tuple, dict[str, list[float]]] = defaultdict(lambda: defaultdict(list))
        self.by_seed: dict[tuple, dict[tuple[str, int], float]] = defaultdict(dict)
        for r in records:
            c = r["cell"]
            self.index[(c["experiment"], c["agent"], c["depth"], c["budget"])][c["arm"]].append(r["success"])
            self.by_seed[(c["experiment"], c["agent"], c["depth"], c["budget"])][(c["arm"], c["seed"])] = r["success"]

    def has(self, experiment: str) -> bool:
        return any(k[0] == experiment for k in self.index)

    def budgets(self, experiment: str) -> list[int]:
        return sorted({k[3] for k in self.index if k[0] == experiment})

    def depths(self, experiment: str) -> list[int]:
        return sorted({k[2] for k in self.index if k[0] == experiment})

    def main_budget(self, experiment: str) -> int | None:
        budgets = self.budgets(experiment)
        return max(budgets) if budgets else None

    def coverage(self, experiment: str, agent: str) -> str:
        """``"6 arms x seeds [0, 1, 2] (72 cells)"``: what a column averages, so a partial run says so."""
        cells = [
            r["cell"] for r in self.records if r["cell"]["experiment"] == experiment and r["cell"]["agent"] == agent
        ]
        arms, seeds = {c["arm"] for c in cells}, sorted({c["seed"] for c in cells})
        return f"{plural(len(arms), 'arm')} x seeds {seeds} ({plural(len(cells), 'cell')})" if cells else "no cells"

    def units(self, experiment: str, agent: str, depth: int, budget: int | None = None) -> dict[str, float]:
        """Per-arm success (mean over seeds)."""
        budget = self.main_budget(experiment) if budget is None else budget
        cells = self.index.get((experiment, agent, depth, budget), {})
        return {arm: float(np.mean(v)) for arm, v in sorted(cells.items())}

    def paired(self, a: tuple, b: tuple) -> tuple[np.ndarray, np.ndarray]:
        """Per-arm values of two (experiment, agent, depth[, budget]) series on their common arms."""
        ua, ub = self.units(*a), self.units(*b)
        arms = sorted(set(ua) & set(ub))
        return np.array([ua[x] for x in arms]), np.array([ub[x] for x in arms])

    def paired_by_seed(self, a: tuple, b: tuple) -> tuple[np.ndarray, np.ndarray]:
        """Per-arm values of two (experiment, agent, depth[, budget]) series over the (arm, seed) cells both have:
        each arm's mean over its common seeds, so a series run at fewer seeds is met on those seeds alone."""

        def cells(series: tuple) -> dict[tuple[str, int], float]:
            experiment, agent, depth, *budget = series
            chosen = budget[0] if budget else self.main_budget(experiment)
            return self.by_seed.get((experiment, agent, depth, chosen), {})

        ca, cb = cells(a), cells(b)
        common = sorted(set(ca) & set(cb))
        arms = sorted({arm for arm, _ in common})
        mean = lambda c, arm: float(np.mean([c[u] for u in common if u[0] == arm]))  # noqa: E731
        return np.array([mean(ca, arm) for arm in arms]), np.array([mean(cb, arm) for arm in arms])

    def plugin_agents(self, experiment: str) -> list[str]:
        """The outside agents (``--agent-plugin`` rows) with cells in ``experiment``, in the order they appear."""
        names: list[str] = []
        for r in self.records:
            c = r["cell"]
            if c["experiment"] == experiment and "plugin" in c.get("tuning", {}) and c["agent"] not in names:
                names.append(c["agent"])
        return names

    def pooled(self, experiment: str, agent: str) -> dict[str, float]:
        """Per-arm mean over the run's depths in K = 2..4 (the regime where progress matters)."""
        depths = [d for d in self.depths(experiment) if d in POOLED]
        per_depth = [self.units(experiment, agent, d) for d in depths]
        arms = sorted(set.intersection(*(set(u) for u in per_depth))) if per_depth else []
        return {arm: float(np.mean([u[arm] for u in per_depth])) for arm in arms}


ONE_ARM = "n/a (one arm)"  # where a CI or a p-value needs several arms and a run has one


def fmt(e: Estimate | None, signed: bool = False) -> str:
    """``mean [low, high]``; a CI over one arm is no interval, and says so."""
    if e is None:
        return "n/a"
    s = "+" if signed else ""
    if e.n_units < 2:
        return f"{e.mean:{s}.3f} [{ONE_ARM}]"
    return f"{e.mean:{s}.3f} [{e.low:{s}.2f}, {e.high:{s}.2f}]"


def markdown_table(header: Sequence[str], rows: Iterable[Sequence]) -> str:
    """The one markdown table form of every report table: ``header``'s cells, the rule, then each row's cells."""
    return "\n".join([markdown_row(header), "|---" * len(header) + "|", *(markdown_row(row) for row in rows)])


def beside_paper(ours: Sequence, theirs: Iterable) -> tuple:
    """Our cells each followed by the paper's value for it: the ``ours | paper`` column pairs of the tables."""
    return tuple(v for pair in zip(ours, theirs, strict=True) for v in pair)


def markdown_row(cells: Sequence) -> str:
    """One table row: each cell's ``str``, between pipes."""
    return "| " + " | ".join(map(str, cells)) + " |"


def plural(n: int, noun: str) -> str:
    """``"1 arm"``, ``"3 arms"``."""
    return f"{n} {noun}{'' if n == 1 else 's'}"


def n_arms_text(n: int) -> str:
    return plural(n, "arm")


def fmt_p(p: float | None, n_units: int) -> str:
    """An exact sign-flip p over ``n_units`` arms (over one arm every sign pattern ties: no test)."""
    if p is None:
        return "n/a"
    return ONE_ARM if n_units < 2 else f"{p:.4f}"


def estimate(values) -> Estimate | None:
    values = np.asarray(list(values), dtype=np.float64)
    return bootstrap_mean_ci(values) if len(values) else None


def diff(a: np.ndarray, b: np.ndarray) -> Estimate | None:
    return paired_difference(a, b) if len(a) else None


def paper_value(values: Sequence, i: int | None) -> str:
    """The paper's value at index ``i`` (e.g. depth K - 1), or a dash where the paper has none."""
    if i is None or not 0 <= i < len(values):
        return "–"
    v = values[i]
    return f"{v:.3f}" if isinstance(v, float) else str(v)


AGENT_STYLES = {
    "deliberative": ("tab:blue", "o"),
    "oracle": ("tab:green", "s"),
    "reactive": ("tab:red", "^"),
    "gru_tuned": ("tab:purple", "d"),
    "expert": ("black", "*"),
}
PAPER_NUDGE = 0.06  # x offset between the paper series' hollow markers, so coinciding values stay visible


def plot_series(ax, x: list, estimates: list[Estimate], agent: str, label: str | None = None) -> None:
    """A mean line with its CI band, in the agent's colour."""
    color, marker = AGENT_STYLES.get(agent, ("tab:gray", "x"))
    ax.plot(x, [e.mean for e in estimates], marker=marker, color=color, label=label or agent.replace("_", " "))
    ax.fill_between(x, [e.low for e in estimates], [e.high for e in estimates], color=color, alpha=0.15)


def plot_paper(ax, x: Sequence, values: Sequence, agent: str, nudge: float = 0.0) -> None:
    """The paper's values for ``agent``: hollow markers on a dotted line, in the agent's colour, ``nudge`` to the side
    (in x units) so that series with the same values stay apart."""
    color, marker = AGENT_STYLES.get(agent, ("tab:gray", "x"))
    ax.plot(
        [v + nudge for v in x], values, linestyle=":", marker=marker, markersize=7, markerfacecolor="none", color=color
    )


def depth_sweep(ax, results: Results, series: Sequence[tuple[str, str, Sequence[float] | None]], title: str) -> bool:
    """Success against depth for ``(experiment, agent, paper values by K)`` series; False if none has cells.

    A series of another experiment than the first (an overlay, such as Table 2's GRU on Fig. 1a) says in its
    label which seeds it averages."""
    drawn = False
    with_paper = [s for s in series if s[2] is not None]
    for experiment, agent, paper in series:
        points = [(d, estimate(results.units(experiment, agent, d).values())) for d in results.depths(experiment)]
        points = [(d, e) for d, e in points if e is not None]
        if points:
            label = "DLS expert (the demos' ceiling)" if agent == "expert" else agent.replace("_", " ")
            if experiment != series[0][0]:
                seeds = sorted(
                    {
                        r["cell"]["seed"]
                        for r in results.records
                        if (r["cell"]["experiment"], r["cell"]["agent"]) == (experiment, agent)
                    }
                )
                label += f" ({experiment}, seed{'s' if len(seeds) > 1 else ''} {', '.join(map(str, seeds))})"
            plot_series(ax, [d for d, _ in points], [e for _, e in points], agent, label=label)
            if paper is not None:
                depths = [d for d, _ in points if d <= len(paper)]
                i = next(j for j, s in enumerate(with_paper) if s[1] == agent)
                nudge = (i - (len(with_paper) - 1) / 2) * PAPER_NUDGE
                plot_paper(ax, depths, [paper[d - 1] for d in depths], agent, nudge)
            drawn = True
    ax.set(xlabel="depth K", ylabel="success", title=title, ylim=(-0.02, 1.02))
    return drawn


def depth_figure(
    results: Results, experiment: str, series: Sequence[tuple[str, str, Sequence[float] | None]], title: str
):
    """A finished success-by-depth figure of ``series`` (see :func:`depth_sweep`), or None when no series has cells."""
    import matplotlib.pyplot as plt  # lazy: loads matplotlib

    fig, ax = plt.subplots(figsize=(5.5, 4.2))
    if not depth_sweep(ax, results, series, title):
        plt.close(fig)
        return None
    ax.set_xticks(results.depths(experiment))
    finish_figure(fig, ax, results, experiment)
    return fig


def finish_figure(fig, ax, results: Results, experiment: str, caption: str = "", outside: bool = False) -> None:
    """Legend (ours solid, the paper's hollow and dotted) and a caption saying what the bands are (and ``caption``);
    ``outside`` puts the legend right of the axes, clear of every series."""
    from matplotlib.lines import Line2D  # lazy: loads matplotlib

    handles, labels = ax.get_legend_handles_labels()
    handles.append(Line2D([], [], linestyle=":", marker="o", markerfacecolor="none", color="black"))
    labels.append("paper (same colour)")
    if outside:
        ax.legend(handles, labels, fontsize=8, loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0)
    else:
        ax.legend(handles, labels, fontsize=8)
    n_arms = len({r["cell"]["arm"] for r in results.records if r["cell"]["experiment"] == experiment})
    text = f"Lines: mean over {n_arms_text(n_arms)}; bands: 95% bootstrap CIs over arms. {caption}".rstrip()
    fig.text(0.01, 0.005, text, fontsize=7)
    fig.tight_layout(rect=(0, 0.03, 1, 1))
