"""Lesson 04's seed table and figure marks. A run *leaves the trap* when an evaluation averages at least
:data:`LEAVES_TRAP` (lesson 03's line) and *reaches 1000* when one averages :data:`SOLVES`, an episode's most."""

from collections.abc import Mapping, Sequence

from matplotlib.figure import Figure

from ddpg_lib.experiments.cells import markdown_table
from ddpg_lib.run.results import RunResult

LEAVES_TRAP, SOLVES = 100.0, 1000.0


def seeds_table(cells: Mapping[tuple[str, str], Sequence[RunResult]], setting: str = "β schedule",
                report: Mapping[tuple[str, str], str] | None = None) -> str:
    """Markdown, one row per ``(simulator, setting)`` key of ``cells``: each seed's best evaluation and its
    step, marked *(warm-up)* where no gradient step had been taken yet (the untrained actor's score); how many
    runs leave the trap and reach 1000 (``not committed`` for a cell without runs); ``report``'s outcome."""
    seeds = {f"seed {s}": "–" for s in sorted({run.seed for runs in cells.values() for run in runs})}
    rows = []
    for (simulator, value), runs in cells.items():
        row = {"simulator": simulator, setting: value, **seeds}
        for r in runs:
            step = r.eval_steps[r.best_index]
            warm = step <= r.config["warmup_steps"] and not r.config.get("updates_during_warmup")
            row[f"seed {r.seed}"] = f"{r.best:.0f} at {step:,}" + (" (warm-up)" if warm else "")
        for name, level in (("leave the trap", LEAVES_TRAP), ("reach 1000", SOLVES)):
            row[name] = f"{sum(r.best >= level for r in runs)} of {len(runs)}" if runs else "not committed"
        rows.append(row if report is None else {**row, "the report": report.get((simulator, value), "–")})
    return markdown_table(rows)


def mark_warmup_and_trap(fig: Figure, warmup_steps: int) -> None:
    """On every panel of ``fig``: the random warm-up ``[0, warmup_steps]`` shaded, the line :data:`LEAVES_TRAP`."""
    label = dict(fontsize=8, color="dimgrey", ha="right")
    for ax in fig.axes:
        ax.axvspan(0, warmup_steps, color="grey", alpha=0.15, lw=0)
        ax.axhline(LEAVES_TRAP, color="dimgrey", ls=":", lw=1)
        ax.text(warmup_steps, 0.97, "random\nwarm-up ", transform=ax.get_xaxis_transform(), va="top", **label)
        ax.text(0.99, LEAVES_TRAP, "leaves the trap", transform=ax.get_yaxis_transform(), va="bottom", **label)
