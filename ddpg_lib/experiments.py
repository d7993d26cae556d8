"""The report's experiments as grids of configs, run resumably and in parallel.

``python -m ddpg_lib reproduce table1`` (or ``figure1``, ``figure2``, ``ablation``, ``alpha0``, ``td3repo``,
``td3repo_onebyone``, ``all``). Each run
writes one file under ``<out>/runs/``, named after what sets it apart (``run_id``); a run whose
complete file already exists is skipped, an interrupted one resumes from its checkpoint, and runs
shared by several experiments (identical configs) are run once.
"""

from __future__ import annotations

import dataclasses
import hashlib
import multiprocessing as mp
import os
import sys
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ddpg_lib.config import PRESETS, TrainConfig, quick_mode
from ddpg_lib.ray_runner import RayOptions
from ddpg_lib.results import RunResult

PENDULUM, HOPPER = "InvertedPendulumBulletEnv-v0", "HopperBulletEnv-v0"
DEFAULT_SEEDS = (0, 1, 2)
FIGURE1_SCHEDULES = ("constant:0", "linear:0:1", "linear:0.6:1", "linear:0:0.1")
# Fields that name a run in every case; any other field differing from its default becomes a tag,
# except those that only set how a run is executed, not what it computes.
_NAMED = ("env_id", "algo", "beta_schedule", "seed")
_UNNAMED = ("checkpoint_every", "torch_threads", "device")


@dataclass(frozen=True)
class Experiment:
    name: str
    description: str
    envs: tuple[str, ...]
    algos: tuple[str, ...] = ("ddpg", "ddpg_per")
    schedules: tuple[str, ...] = ("constant:0",)
    variants: tuple[tuple[tuple[str, object], ...], ...] = ((),)  # extra field settings, one run each
    fixed: tuple[tuple[str, object], ...] = ()  # field settings of every run (before the variant's)
    versus: bool = False  # the table puts DDPG and DDPG + PER side by side, one row per task

    def configs(self, seeds: Iterable[int] = DEFAULT_SEEDS, **overrides: object) -> list[TrainConfig]:
        """Every config of the grid (env x algo x schedule x variant x seed), with ``overrides``."""
        out = []
        for env_id in self.envs:
            for algo in self.algos:
                schedules = self.schedules if algo == "ddpg_per" else ("constant:0",)
                for schedule in schedules:
                    for variant in self.variants:
                        for seed in seeds:
                            fields = dict(env_id=env_id, algo=algo, beta_schedule=schedule, seed=seed)
                            fields.update(dict(self.fixed))
                            fields.update(dict(variant))
                            fields.update(overrides)
                            out.append(TrainConfig(**fields))  # type: ignore[arg-type]
        return out


TD3_REPO = tuple(PRESETS["td3-repo"].items())
# The preset's fields that change training (eval_repeat_starts only changes what is measured).
TD3_REPO_TRAINING = tuple((k, v) for k, v in TD3_REPO if k != "eval_repeat_starts")


def _one_at_a_time(start: tuple[tuple[str, object], ...], fields: tuple[tuple[str, object], ...],
                   preset: tuple[tuple[str, object], ...]) -> tuple[tuple[tuple[str, object], ...], ...]:
    """Defaults, each field switched on alone, the full preset, and the preset with each field off."""
    on = tuple((item,) for item in fields)
    off = tuple(tuple(p for p in preset if p[0] != name) for name, _ in fields)
    return (start, *on, preset, *off)


EXPERIMENTS: dict[str, Experiment] = {e.name: e for e in [
    Experiment("table1", "Table 1: max average evaluation return, DDPG vs DDPG+PER (beta 0)",
               envs=(PENDULUM, HOPPER), versus=True),
    Experiment("figure2", "Figure 2: learning curves of DDPG vs DDPG+PER (beta 0) on both tasks",
               envs=(PENDULUM, HOPPER), versus=True),
    Experiment("figure1", "Figure 1: beta schedules for DDPG+PER on the pendulum, plus 0 -> 0.1",
               envs=(PENDULUM,), algos=("ddpg_per",), schedules=FIGURE1_SCHEDULES),
    Experiment("ablation", "What the report leaves unsaid: random warm-up and batch norm",
               envs=(PENDULUM, HOPPER),
               variants=((("warmup_steps", 0),), (), (("batch_norm", True),))),
    Experiment("alpha0", "Control: DDPG+PER with alpha 0 (the same buffer, no prioritisation) on the pendulum",
               envs=(PENDULUM,), algos=("ddpg_per",), variants=((("alpha", 0.0),),)),
    Experiment("td3repo", "Table 1 under the td3-repo preset (the report's likely code path)",
               envs=(PENDULUM, HOPPER), variants=(TD3_REPO,), versus=True),
    Experiment("td3repo_onebyone", "Which detail of the td3-repo preset decides the pendulum: DDPG+PER, "
               "40k steps, each field on from the defaults and off from the preset",
               envs=(PENDULUM,), algos=("ddpg_per",), fixed=(("total_steps", 40_000),),
               variants=_one_at_a_time((), TD3_REPO_TRAINING, TD3_REPO)),
]}
ALL = ("table1", "figure1")  # figure2 uses table1's runs; the ablation and the alpha0 control on request


MAX_TAGS_LENGTH = 120  # longer tag lists are shortened to a digest: file names stay under 255 bytes


def run_id(config: TrainConfig) -> str:
    """``<env>__<algo>[__beta-<schedule>][__<field>-<value>...]__seed<k>``, tags for non-defaults.

    A config that has every value of a preset is tagged ``preset-<name>`` instead of those fields;
    a tag list longer than ``MAX_TAGS_LENGTH`` characters becomes ``tags-<digest>`` (the run file
    holds the full config either way).
    """
    defaults = TrainConfig()
    parts = [config.env_id, config.algo]
    if config.algo == "ddpg_per":
        parts.append("beta-" + config.beta_schedule.replace(":", "_"))
    preset_fields: set[str] = set()
    for name, values in PRESETS.items():
        if all(getattr(config, k) == v for k, v in values.items()):
            parts.append(f"preset-{name}")
            preset_fields |= set(values)
    tags = [f"{f.name}-{getattr(config, f.name)}" for f in dataclasses.fields(TrainConfig)
            if f.name not in _NAMED + _UNNAMED + tuple(preset_fields)
            and getattr(config, f.name) != getattr(defaults, f.name)]
    if len("__".join(tags)) > MAX_TAGS_LENGTH:
        tags = ["tags-" + hashlib.sha1("__".join(tags).encode()).hexdigest()[:12]]
    return "__".join(parts + tags + [f"seed{config.seed}"])


def run_path(config: TrainConfig, out_dir: str | os.PathLike) -> Path:
    return Path(out_dir) / "runs" / f"{run_id(config)}.json"


def is_done(config: TrainConfig, out_dir: str | os.PathLike) -> bool:
    """True if a complete run file with exactly this config exists."""
    path = run_path(config, out_dir)
    if not path.exists():
        return False
    try:
        run = RunResult.load(path)
    except (ValueError, KeyError, OSError):
        return False
    return run.status == "complete" and _computed(run.config) == _computed(config.to_dict())


def _computed(config: dict) -> dict:
    """A config with every field (those added since the file was written take their defaults, which
    reproduce what older code did) and without the fields that only set how a run is executed."""
    full = TrainConfig.from_dict(config).to_dict()
    return {k: v for k, v in full.items() if k not in _UNNAMED}


def _run_one(args: tuple[TrainConfig, str]) -> bool:
    """Train one run unless another process holds its lock or has finished it; True if this one trained it."""
    from ddpg_lib.locks import run_lock
    from ddpg_lib.train import train

    config, out_dir = args
    path = run_path(config, out_dir)
    with run_lock(path) as mine:
        if not mine or is_done(config, out_dir):  # another process has it, or finished it meanwhile
            return False
        train(config, run_path=path, resume=True, progress=False)
    return True


class GridIncomplete(RuntimeError):
    """Some runs of a grid failed after their retries; ``failed`` names them."""

    def __init__(self, failed: list[str]) -> None:
        super().__init__(f"{len(failed)} runs failed after their retries: {'; '.join(failed)}")
        self.failed = failed


def run_configs(configs: Sequence[TrainConfig], out_dir: str | os.PathLike, jobs: int | None = None,
                progress: bool = True, ray: RayOptions | None = None) -> list[Path]:
    """Run every config that has no complete file yet, ``jobs`` processes at a time (default: cores).

    A run whose lock another live process holds (a concurrent ``reproduce`` on the same folder) is
    left to it. With ``ray``, the runs become tasks on a Ray cluster instead (``ddpg_lib.ray_runner``);
    runs that fail after their retries raise :class:`GridIncomplete` once the others are done.
    Returns the run-file paths of all ``configs`` (existing and new), in order.
    """
    from ddpg_lib.progress import progress_bar

    unique = list({run_id(c): c for c in configs}.values())
    todo = [c for c in unique if not is_done(c, out_dir)]
    if ray is not None:
        from ddpg_lib.ray_runner import run_on_ray

        failed = run_on_ray(todo, [run_path(c, out_dir) for c in todo], ray, progress=progress) if todo else []
        if failed:
            raise GridIncomplete(failed)
        return [run_path(c, out_dir) for c in configs]
    jobs = max(1, min(jobs or os.cpu_count() or 1, len(todo) or 1))
    bar = progress_bar(total=len(unique), initial=len(unique) - len(todo), desc=f"runs ({jobs} in parallel)",
                       unit="run", disable=not progress)
    t0 = time.perf_counter()
    ran = []
    if todo:
        work = [(c, str(out_dir)) for c in todo]
        if jobs == 1:
            for item in work:
                ran.append(_run_one(item))
                bar.update(1)
        else:
            with mp.get_context("spawn").Pool(jobs, maxtasksperchild=1) as pool:
                for mine in pool.imap_unordered(_run_one, work):
                    ran.append(mine)
                    bar.update(1)
    bar.close()
    others = ran.count(False)
    if progress and todo:
        print(f"{ran.count(True)} runs in {(time.perf_counter() - t0) / 60:.1f} min"
              + (f"; {others} run or finished by another process" if others else ""))
    return [run_path(c, out_dir) for c in configs]


def experiment_configs(name: str, seeds: Iterable[int] | None = None, **overrides: object) -> list[TrainConfig]:
    if name not in EXPERIMENTS:
        raise ValueError(f"unknown experiment {name!r}; choose from {sorted(EXPERIMENTS)} or 'all'")
    return EXPERIMENTS[name].configs(DEFAULT_SEEDS if seeds is None else seeds, **overrides)


# -- tables and figures -------------------------------------------------------------------------------
# Table 1 of the report: max average evaluation return, mean +- std over 3 seeds.
REPORT_TABLE1 = {PENDULUM: {"ddpg": (1000.0, 0.0), "ddpg_per": (1000.0, 0.0)},
                 HOPPER: {"ddpg": (826.9, 88.3), "ddpg_per": (1062.4, 175.6)}}
# Figure 1 of the report gives curves only; its text says which schedules reached 1000.
REPORT_FIGURE1 = {"constant:0": "succeeded", "linear:0:1": "failed", "linear:0.6:1": "failed",
                  "linear:0:0.1": "proposed, not run"}
# Fields that set a run's length or machinery rather than what is learned; runs that differ only in
# these (and the seed) belong to the same cell of an experiment.
BUDGET_FIELDS = ("seed", "total_steps", "eval_every", "eval_episodes", "log_every", "checkpoint_every",
                 "torch_threads", "device")
ALGO_LABELS = {"ddpg": "DDPG", "ddpg_per": "DDPG + PER"}


def cell_key(config: dict) -> tuple:
    return tuple(sorted((k, v) for k, v in config.items() if k not in BUDGET_FIELDS))


def short_env(env_id: str) -> str:
    return env_id.replace("BulletEnv-v0", "").replace("-v5", " (MuJoCo)")


def cell_label(config: TrainConfig, experiment: Experiment) -> tuple[str, str]:
    """(panel, curve) labels of a grid cell; in a grid with variants, the curve names the fields the
    cell changes from the defaults."""
    if experiment.name == "figure1":
        return short_env(config.env_id), f"beta {config.beta_schedule.replace(':', ' ')}"
    varied = sorted({field for variant in experiment.variants for field, _ in variant})
    if varied:
        defaults = TrainConfig()
        changed = [f"{k}={getattr(config, k)}" for k in varied if getattr(config, k) != getattr(defaults, k)]
        return f"{short_env(config.env_id)}, {ALGO_LABELS[config.algo]}", ", ".join(changed) or "defaults (10k warm-up)"
    return short_env(config.env_id), ALGO_LABELS[config.algo]


def load_runs(out_dir: str | os.PathLike) -> list[RunResult]:
    """Every complete run file under ``<out_dir>/runs`` (or in ``out_dir`` itself where it has no
    ``runs/``, as ``train``'s output folder); unreadable ones are skipped and named on stderr."""
    runs = []
    folder = Path(out_dir, "runs") if Path(out_dir, "runs").is_dir() else Path(out_dir)  # or run files themselves
    for path in sorted(folder.glob("*.json")):
        try:
            run = RunResult.load(path)
        except ValueError as err:  # one damaged file must not stop a report of the others
            print(f"skipping {err}", file=sys.stderr)
            continue
        if run.status == "complete":
            run.config = TrainConfig.from_dict(run.config).to_dict()  # fields added since take their defaults
            runs.append(run)
    return runs


Groups = list[tuple[TrainConfig, list[RunResult]]]


def group_runs(experiment: Experiment, runs: Sequence[RunResult]) -> Groups:
    """Runs of each cell (template config with seed 0) of ``experiment``, sorted by seed.

    Where a cell's runs differ in length, the most common evaluation schedule is kept.
    """
    groups: Groups = []
    for template in experiment.configs(seeds=[0]):
        key = cell_key(template.to_dict())
        members = [r for r in runs if cell_key(r.config) == key]
        # Runs of the experiment's own length where the cell has any (the same settings also run at
        # other lengths in other experiments); in quick mode, whose runs are all shortened, the most
        # common length otherwise.
        wanted = dict(experiment.fixed).get("total_steps", TrainConfig().total_steps)
        own_length = [r for r in members if r.config["total_steps"] == wanted]
        if own_length or not quick_mode():
            members = own_length
        if members:
            schedules = [tuple(r.eval_steps) for r in members]
            common = max(set(schedules), key=schedules.count)
            members = sorted((r for r in members if tuple(r.eval_steps) == common), key=lambda r: r.seed)
        groups.append((template, members))
    return groups


def _fmt(mean: float, std: float) -> str:
    return f"{mean:.1f} ± {std:.1f}"


def _fmt_values(values: np.ndarray) -> str:
    """Mean ± sample std (ddof=1; 0 for a single value)."""
    return _fmt(values.mean(), values.std(ddof=1) if values.size > 1 else 0.0)


def table_rows(experiment: Experiment, groups: Groups) -> list[dict]:
    """One row per cell, or for table1/figure2 one row per environment with both algorithms."""
    from ddpg_lib.stats import bootstrap_diff_ci, probability_of_improvement, summarize, welch_p_value

    rows: list[dict] = []
    if experiment.versus:
        for env_id in experiment.envs:
            cells = {c.algo: runs for c, runs in groups if c.env_id == env_id}
            if not all(cells.get(a) for a in ("ddpg", "ddpg_per")):
                continue
            row: dict = {"environment": short_env(env_id)}
            best = {a: np.array([r.best for r in cells[a]]) for a in ("ddpg", "ddpg_per")}
            for algo, values in best.items():
                s = summarize(values)
                final = np.array([r.final for r in cells[algo]])
                row[f"{ALGO_LABELS[algo]} max"] = _fmt(s.mean, s.std)
                row[f"{ALGO_LABELS[algo]} max 95% CI"] = f"[{s.ci_low:.1f}, {s.ci_high:.1f}]"
                row[f"{ALGO_LABELS[algo]} final"] = _fmt_values(final)
                report = REPORT_TABLE1.get(env_id, {}).get(algo)
                row[f"report {ALGO_LABELS[algo]}"] = _fmt(*report) if report else "-"
            lo, hi = bootstrap_diff_ci(best["ddpg"], best["ddpg_per"])
            diff = best["ddpg_per"].mean() - best["ddpg"].mean()
            row["PER − DDPG max, 95% CI"] = f"{diff:+.1f} [{lo:+.1f}, {hi:+.1f}]"
            p = welch_p_value(best["ddpg"], best["ddpg_per"])
            row["Welch p"] = "-" if p != p else f"{p:.3f}"
            row["P(PER > DDPG)"] = f"{probability_of_improvement(best['ddpg'], best['ddpg_per']):.2f}"
            row["seeds"] = f"{len(cells['ddpg'])} / {len(cells['ddpg_per'])}"
            rows.append(row)
        return rows
    for template, runs in groups:
        if not runs:
            continue
        panel, curve = cell_label(template, experiment)
        best = np.array([r.best for r in runs])
        final = np.array([r.final for r in runs])
        s = summarize(best)
        row = {"task": panel, "setting": curve, "max": _fmt(s.mean, s.std),
               "max 95% CI": f"[{s.ci_low:.1f}, {s.ci_high:.1f}]",
               "final": _fmt_values(final),
               "seeds": len(runs)}
        if experiment.name == "figure1":
            row["report"] = REPORT_FIGURE1.get(template.beta_schedule, "-")
        rows.append(row)
    return rows


def _row_key(row: dict) -> tuple:
    return (row["environment"],) if "environment" in row else (row["task"], row["setting"])


def _with_all_seed_rows(rows: Sequence[dict], all_rows: Sequence[dict]) -> list[dict]:
    """``rows`` (seeds 0-2), each followed by its row over every seed where that one has more runs;
    the extra row's label says so."""
    extra = {_row_key(r): r for r in all_rows}
    out: list[dict] = []
    for row in rows:
        out.append(row)
        more = extra.pop(_row_key(row), None)
        if more is not None and more["seeds"] != row["seeds"]:
            out.append(_label_all_seeds(more))
    out += [_label_all_seeds(r) for r in extra.values()]  # cells with no run on seeds 0-2
    return out


def _label_all_seeds(row: dict) -> dict:
    row = dict(row)
    field = "environment" if "environment" in row else "setting"
    row[field] = f"{row[field]}, all seeds"
    return row


def markdown_table(rows: Sequence[dict]) -> str:
    if not rows:
        return "(no complete runs)\n"
    cols = list(rows[0])
    lines = ["| " + " | ".join(cols) + " |", "|" + "|".join("---" for _ in cols) + "|"]
    lines += ["| " + " | ".join(str(r.get(c, "")) for c in cols) + " |" for r in rows]
    return "\n".join(lines) + "\n"


def write_outputs(name: str, out_dir: str | os.PathLike, runs: Sequence[RunResult] | None = None,
                  verbose: bool = True) -> Path | None:
    """Figure (PNG + SVG) and table (Markdown + CSV) of one experiment under ``<out_dir>/<name>/``."""
    import csv

    import matplotlib.pyplot as plt

    from ddpg_lib.plotting import plot_groups

    experiment = EXPERIMENTS[name]
    runs = load_runs(out_dir) if runs is None else runs
    all_groups = group_runs(experiment, runs)
    if not any(members for _, members in all_groups):
        return None
    # The figure and the main rows use the protocol's seeds 0-2, as the report did; cells with more
    # seeds get a second row over all of them.
    groups = group_runs(experiment, [r for r in runs if r.seed in DEFAULT_SEEDS])
    if not any(members for _, members in groups):
        groups = all_groups
    folder = Path(out_dir) / name
    folder.mkdir(parents=True, exist_ok=True)
    panels: dict[str, dict[str, list[RunResult]]] = {}
    for template, members in groups:
        panel, curve = cell_label(template, experiment)
        panels.setdefault(panel, {})[curve] = members
    fig = plot_groups(panels, title=experiment.description)
    for ext in ("png", "svg"):
        fig.savefig(folder / f"figure.{ext}", dpi=110, bbox_inches="tight")
    plt.close(fig)
    rows = _with_all_seed_rows(table_rows(experiment, groups), table_rows(experiment, all_groups))
    note = ("max: the maximum over evaluations of the 10-episode mean return, mean ± std over seeds "
            "(the report's metric; biased upward, since it is the max of ~50 noisy evaluations). "
            "final: the last evaluation. CIs: 95% percentile bootstrap over seeds (scipy.stats.bootstrap). "
            "P(PER > DDPG): the chance that a DDPG + PER run's max beats a DDPG run's (ties count half).\n")
    (folder / "table.md").write_text(f"# {experiment.description}\n\n" + markdown_table(rows) + "\n" + note)
    with open(folder / "table.csv", "w", newline="") as f:
        if rows:
            writer = csv.DictWriter(f, fieldnames=list(rows[0]))
            writer.writeheader()
            writer.writerows(rows)
    if verbose:
        print(f"\n{experiment.description}\n" + markdown_table(rows) + f"-> {folder}/")
    return folder


def reproduce(name: str, seeds: Sequence[int] | None = None, total_steps: int | None = None,
              jobs: int | None = None, out_dir: str | os.PathLike | None = None,
              progress: bool = True, ray: RayOptions | None = None) -> list[Path]:
    """Run experiment ``name`` (or ``all``), skipping finished runs, then write its tables and figures.

    In quick mode (``DDPG_LIB_QUICK=1``) runs are 2,000 steps with one seed, in ``results_quick/``.
    Only budget fields change there (``BUDGET_FIELDS``), so the warm-up of 10,000 random steps fills
    every quick run: it checks the machinery, not learning.
    """
    from ddpg_lib.config import quick_mode

    names = list(ALL) if name == "all" else [name]
    for n in names:
        if n not in EXPERIMENTS:
            raise ValueError(f"unknown experiment {n!r}; choose from {sorted(EXPERIMENTS)} or 'all'")
    overrides: dict[str, object] = {}
    if quick_mode():
        overrides = dict(total_steps=2_000, eval_every=1_000, eval_episodes=1)
        seeds = seeds if seeds is not None else [0]
        out_dir = out_dir if out_dir is not None else "results_quick"
    if total_steps is not None:
        overrides["total_steps"] = total_steps
    out_dir = out_dir if out_dir is not None else "results"
    configs = [c for n in names for c in experiment_configs(n, seeds, **overrides)]
    try:
        paths = run_configs(configs, out_dir, jobs=jobs, progress=progress, ray=ray)
    finally:  # the tables show every finished run, also when some failed
        runs = load_runs(out_dir)
        for n in names:
            write_outputs(n, out_dir, runs)
        if name in ("table1", "all"):
            write_outputs("figure2", out_dir, runs)
    return paths


def report(out_dir: str | os.PathLike = "results") -> list[Path]:
    """Rebuild every experiment's tables and figures from the run files in ``out_dir`` alone."""
    runs = load_runs(out_dir)
    if not runs:
        raise ValueError(f"no complete run files in {Path(out_dir) / 'runs'} or {Path(out_dir)}")
    written = [write_outputs(name, out_dir, runs) for name in EXPERIMENTS]
    return [p for p in written if p is not None]
