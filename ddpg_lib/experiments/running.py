"""Running a grid: every config without a complete run file, resumably, in processes or on Ray.

A run whose complete file already exists is skipped, an interrupted one resumes from its checkpoint,
and a run locked by another live process (a concurrent ``reproduce`` or ``train`` on the same folder) is
left to it: waited for where that process is verifiably training it on this host, otherwise named at the
end, when the grid fails (:class:`RunsNotFinished`). Runs go one per spawned process; SIGINT and SIGTERM
reach every run in progress, which checkpoints before the grid stops (:func:`grid_interrupted`).
:func:`reproduce` runs an experiment this way and then writes its tables and figures.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import signal
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ddpg_lib.core.validation import choice
from ddpg_lib.experiments.cells import load_runs
from ddpg_lib.experiments.grids import EXPERIMENTS, experiment_configs, experiment_names
from ddpg_lib.experiments.naming import run_file_path, run_id
from ddpg_lib.experiments.quick import QUICK_BUDGET, QUICK_RESULTS, QUICK_SEEDS, quick_values
from ddpg_lib.experiments.ray_runner import RayOptions
from ddpg_lib.experiments.reporting import write_outputs
from ddpg_lib.run.config import TrainConfig
from ddpg_lib.run.interrupts import handling_signals, interrupted_by
from ddpg_lib.run.run_files import RunFiles, finished_run


def is_done(config: TrainConfig, out_dir: str | os.PathLike) -> bool:
    """True if a complete run file exists that computed this config: the same values in every field but
    the execution ones (:func:`~ddpg_lib.run.config.computation_differences`, the rule a resume follows
    too); fields added since the file was written take their defaults, which reproduce what older code did."""
    try:
        return finished_run(config, run_file_path(config, out_dir)) is not None
    except (ValueError, OSError):  # unreadable, or the run of another config
        return False


# "trained", "done" (finished by another process meanwhile), "locked" (another holds it); for a run in a
# process of its own also "interrupted" (stopped by a signal, after its checkpoint) and "failed".
RunOutcome = str


def run_one(args: tuple[TrainConfig, str]) -> RunOutcome:
    """Train one run unless another process holds its lock or has finished it: ``"trained"`` where this
    process trained it, ``"done"`` where another finished it meanwhile, ``"locked"`` where another holds it."""
    from ddpg_lib.experiments.locks import run_lock
    from ddpg_lib.run.training import train

    config, out_dir = args
    path = run_file_path(config, out_dir)
    with run_lock(path) as mine:
        if not mine:
            return "locked"
        if is_done(config, out_dir):  # another process finished it meanwhile
            return "done"
        train(config, run_path=path, resume=True, progress=False)
    return "trained"


class GridIncomplete(RuntimeError):
    """Some runs of a grid failed after their retries; ``failed`` names them."""

    def __init__(self, failed: list[str]) -> None:
        super().__init__(f"{len(failed)} runs failed after their retries: {'; '.join(failed)}")
        self.failed = failed


class RunsNotFinished(GridIncomplete):
    """A grid run in processes ended with runs unfinished: ``failed`` (an error, or a signal to that run
    alone) and ``locked`` (held by a process this one cannot vouch for, or for longer than a run takes)."""

    def __init__(self, failed: list[str], locked: list[str]) -> None:
        parts = [f"{len(failed)} did not finish: {'; '.join(failed)}"] if failed else []
        if locked:
            parts.append(f"{len(locked)} skipped, locked by another process: {'; '.join(locked)}")
        RuntimeError.__init__(self, "the grid is incomplete: " + "; ".join(parts))
        self.failed, self.locked = failed, locked


def grid_interrupted(signum: int, interrupted: list[str]) -> KeyboardInterrupt:
    """What a grid raises when Ctrl-C (SIGINT) or SIGTERM stopped it once its runs in progress had
    checkpointed: a ``KeyboardInterrupt`` (:func:`ddpg_lib.run.interrupts.interrupted_by`) whose ``signum`` says
    which signal and whose ``interrupted`` names those runs (they resume when the grid is run again)."""

    interrupt = interrupted_by(signum, f"interrupted by {signal.Signals(signum).name}: {len(interrupted)} runs "
                               "checkpointed" + (f" ({', '.join(interrupted)})" if interrupted else "")
                               + "; run the same command again to resume them")
    interrupt.interrupted = interrupted  # type: ignore[attr-defined]
    return interrupt


def run_configs(configs: Sequence[TrainConfig], out_dir: str | os.PathLike, jobs: int | None = None,
                progress: bool = True, ray: RayOptions | None = None) -> list[Path]:
    """Run every config that has no complete file yet, ``jobs`` processes at a time (default: cores).

    Configs with the same run id are run once. With ``ray``, the runs become tasks on a Ray cluster
    instead (``ddpg_lib.experiments.ray_runner``); runs that fail after their retries raise
    :class:`GridIncomplete` once the others are done.
    Returns the run-file paths of all ``configs`` (existing and new), in order.
    """
    unique = list({run_id(c): c for c in configs}.values())
    todo = [c for c in unique if not is_done(c, out_dir)]
    if ray is not None:
        _run_on_ray(todo, out_dir, ray, progress)
    else:
        _run_in_processes(todo, out_dir, jobs, len(unique), progress)
    return [run_file_path(c, out_dir) for c in configs]


def _run_on_ray(todo: Sequence[TrainConfig], out_dir: str | os.PathLike, ray: RayOptions, progress: bool) -> None:
    """Run ``todo`` as Ray tasks; :class:`GridIncomplete` names those that failed after their retries."""
    from ddpg_lib.experiments.ray_runner import run_on_ray

    failed = run_on_ray(todo, [run_file_path(c, out_dir) for c in todo], ray, progress=progress) if todo else []
    if failed:
        raise GridIncomplete(failed)


def _run_in_processes(todo: Sequence[TrainConfig], out_dir: str | os.PathLike, jobs: int | None, total: int,
                      progress: bool) -> None:
    """Run ``todo`` in ``jobs`` spawned processes (in this one for a single job), with a progress bar
    over the ``total`` runs of the grid; say how many ran here and how many another process took.

    Runs another process of this host is training are waited for; runs that failed, or that stay locked
    by a process this one cannot vouch for, raise :class:`RunsNotFinished` at the end, naming each.
    """
    from ddpg_lib.run.progress import progress_bar

    jobs = max(1, min(jobs or os.cpu_count() or 1, len(todo) or 1))
    bar = progress_bar(total=total, initial=total - len(todo), desc=f"runs ({jobs} in parallel)", unit="run",
                       disable=not progress)
    t0 = time.perf_counter()
    try:
        outcomes = _run_here(todo, out_dir, bar) if jobs == 1 else _Workers(jobs, out_dir, bar).run(todo)
    finally:
        bar.close()
    locked = _settle_locked([c for c in todo if outcomes[run_id(c)] == "locked"], out_dir)
    failed = [f"{rid} ({'stopped by a signal' if outcome == 'interrupted' else 'failed, its error is printed above'})"
              for rid, outcome in outcomes.items() if outcome in ("failed", "interrupted")]
    trained = list(outcomes.values()).count("trained")
    others = len(outcomes) - trained - len(failed) - len(locked)
    if progress and todo:
        print(f"{trained} runs in {(time.perf_counter() - t0) / 60:.1f} min"
              + (f"; {others} run or finished by another process" if others else ""))
    if failed or locked:
        raise RunsNotFinished(failed, locked)


def _run_here(todo: Sequence[TrainConfig], out_dir: str | os.PathLike, bar: Any) -> dict[str, RunOutcome]:
    """Run ``todo`` one after the other in this process; a run stopped by a signal (after its checkpoint)
    stops the grid (:func:`grid_interrupted`)."""

    outcomes: dict[str, RunOutcome] = {}
    for config in todo:
        try:
            outcomes[run_id(config)] = run_one((config, str(out_dir)))
        except KeyboardInterrupt as err:
            raise grid_interrupted(getattr(err, "signum", signal.SIGINT), [run_id(config)]) from None
        bar.update(1)
    return outcomes


_EXIT_CODES = {"trained": 0, "done": 3, "locked": 4}  # a run's process reports its outcome in its exit code
_OUTCOMES = {code: outcome for outcome, code in _EXIT_CODES.items()}


def _run_child(item: tuple[TrainConfig, str]) -> None:
    """One run in a spawned process of its own process group (a terminal's Ctrl-C reaches the grid's
    process alone, which forwards it once); its outcome, or the signal that stopped it, is its exit code."""
    try:
        os.setpgid(0, 0)
    except OSError:
        pass
    try:
        outcome = run_one(item)
    except KeyboardInterrupt as err:  # stopped by a forwarded signal, after the checkpoint if it was training
        sys.exit(128 + getattr(err, "signum", signal.SIGINT))
    sys.exit(_EXIT_CODES[outcome])


def _outcome_of(code: int, interrupting: bool) -> RunOutcome:
    """What a run's exit code says: its outcome, ``interrupted`` (stopped by a signal, after its checkpoint,
    or at all while the grid is being interrupted) or ``failed``."""
    if code in _OUTCOMES:
        return _OUTCOMES[code]
    stopped = code in (128 + signal.SIGINT, 128 + signal.SIGTERM, -signal.SIGINT, -signal.SIGTERM)
    return "interrupted" if stopped or interrupting else "failed"


class _Workers:
    """Runs in spawned processes, ``jobs`` at a time and one process per run. SIGINT or SIGTERM to this
    process is forwarded to every run in progress, which checkpoints and exits; no new run starts, and once
    they have all exited :func:`grid_interrupted` names them. A second signal is forwarded too: the runs
    then stop at once, keeping their previous checkpoint."""

    def __init__(self, jobs: int, out_dir: str | os.PathLike, bar: Any) -> None:
        self.jobs, self.out_dir, self.bar = jobs, str(out_dir), bar
        self.running: dict[str, Any] = {}  # run id -> its process
        self.signum: int | None = None

    def run(self, todo: Sequence[TrainConfig]) -> dict[str, RunOutcome]:
        pending, outcomes = list(todo), {}
        with handling_signals(self._forward):
            while self.running or (pending and self.signum is None):
                while pending and len(self.running) < self.jobs and self.signum is None:
                    self._start(pending.pop(0))
                for rid, code in self._exited():
                    outcomes[rid] = _outcome_of(code, interrupting=self.signum is not None)
                    self.bar.update(1)
        if self.signum is not None:
            raise grid_interrupted(self.signum, [rid for rid, o in outcomes.items() if o == "interrupted"])
        return outcomes

    def _start(self, config: TrainConfig) -> None:
        process = mp.get_context("spawn").Process(target=_run_child, args=((config, self.out_dir),))
        process.start()
        self.running[run_id(config)] = process
        if self.signum is not None:  # the signal landed while the process started, before it was listed
            self._signal(process, self.signum)

    def _exited(self) -> list[tuple[str, int]]:
        """(run id, exit code) of the processes that exit within a second."""
        from multiprocessing.connection import wait

        by_sentinel = {process.sentinel: rid for rid, process in self.running.items()}
        exited = []
        for sentinel in wait(list(by_sentinel), timeout=1.0):
            process = self.running.pop(by_sentinel[sentinel])
            process.join()
            exited.append((by_sentinel[sentinel], process.exitcode))
        return exited

    def _forward(self, signum: int, frame: Any) -> None:
        self.signum = self.signum or signum
        for process in list(self.running.values()):
            self._signal(process, signum)

    @staticmethod
    def _signal(process: Any, signum: int) -> None:
        try:
            os.kill(process.pid, signum)
        except ProcessLookupError:
            pass


# A grid waits for a run another process holds no longer than its steps take at this rate (and ten minutes,
# for starting up): full-protocol runs do 100-300 steps/s, which leaves room for a machine many times slower.
SLOWEST_STEPS_PER_SECOND = 5.0
SHORTEST_RUN_SECONDS = 600.0
LOCK_POLL_SECONDS = 2.0


def _settle_locked(configs: Sequence[TrainConfig], out_dir: str | os.PathLike) -> list[str]:
    """Wait for the runs of ``configs`` that other processes hold; describe those still unfinished after that
    (who holds the lock, or that it was released), skipping those now done."""
    unsettled = []
    for config in configs:
        path = run_file_path(config, out_dir)
        owner = _wait_for_owner(path, _longest_run_seconds(config))
        if not is_done(config, out_dir):
            unsettled.append(_describe_lock(path, config, owner))
    return unsettled


def _longest_run_seconds(config: TrainConfig) -> float:
    """The longest a run of ``config`` can take: its steps at the slowest rate, or ten minutes."""
    return max(SHORTEST_RUN_SECONDS, config.total_steps / SLOWEST_STEPS_PER_SECOND)


def _wait_for_owner(path: Path, longest: float) -> Any:
    """The lock's recorded owner once it is no longer one to wait for: the lock is no longer held, or has
    been held for longer than ``longest`` seconds."""
    from ddpg_lib.experiments.locks import lock_is_held, lock_owner

    owner = lock_owner(path)
    while lock_is_held(path) and (owner is None or owner.age() < longest):
        time.sleep(LOCK_POLL_SECONDS)
        owner = lock_owner(path)
    return owner


def _describe_lock(path: Path, config: TrainConfig, owner: Any) -> str:
    """``<run id> (<owner>; what to do)`` for a run that another process locked and did not finish."""
    from ddpg_lib.experiments.locks import lock_is_held

    if not lock_is_held(path):
        return f"{path.stem} (its owner released the lock before the run finished: run the grid again to resume it)"
    longest = _longest_run_seconds(config)
    took = f"{longest / 3600:.1f} h" if longest >= 3600 else f"{longest / 60:.0f} min"
    who = owner.describe() if owner is not None else "owner unrecorded"
    return (f"{path.stem} (lock {RunFiles(path).lock}: {who}; held longer than the {took} a run of "
            f"{config.total_steps} steps can take: stop that process if it is not training this run)")


def reproduce(name: str, seeds: Sequence[int] | None = None, total_steps: int | None = None,
              jobs: int | None = None, out_dir: str | os.PathLike | None = None,
              progress: bool = True, ray: RayOptions | None = None, simulator: str = "pybullet",
              env_id: str | None = None) -> list[Path]:
    """Run experiment ``name`` (or ``all``), skipping finished runs, then write its tables and figures
    and those of the experiments that share its runs (``runs_of``); returns the run-file paths.

    ``simulator="mujoco"`` runs the experiment's MuJoCo twin (``<name>_mujoco``: the same grid on
    ``InvertedPendulum-v5`` and ``Hopper-v5``); ``env_id`` keeps only the runs on that one of its tasks
    (e.g. more Hopper seeds). In quick mode (``DDPG_LIB_QUICK=1``) only the budget fields change
    (:data:`ddpg_lib.experiments.quick.QUICK_BUDGET`), with seed 0 alone, in ``results_quick/``;
    ``seeds``, ``total_steps`` and ``out_dir``, where given, win (see :mod:`ddpg_lib.experiments.quick`).

    Ctrl-C and SIGTERM reach the runs in progress, which checkpoint first; then Ctrl-C raises
    ``KeyboardInterrupt`` (:func:`grid_interrupted`) after writing the tables, and SIGTERM exits at once
    with code 143 (128 + 15). Either way a message names the runs to resume: run the same grid again.
    """
    names = experiment_names(name, simulator)
    seeds, overrides, out_dir = _grid_settings(seeds, total_steps, out_dir)
    configs = _grid_configs(names, seeds, overrides, env_id)
    sharing = [e.name for e in EXPERIMENTS.values() if e.runs_of in names and e.name not in names]
    return _run_then_tabulate(configs, (*names, *sharing), out_dir, jobs, progress, ray)


def _grid_settings(seeds: Sequence[int] | None, total_steps: int | None,
                   out_dir: str | os.PathLike | None) -> tuple[Sequence[int] | None, dict[str, Any], str | os.PathLike]:
    """:func:`reproduce`'s seeds (None: the experiment's own), budget overrides and results folder: the
    full grid's, then quick mode's over them, then the arguments given over both
    (:func:`~ddpg_lib.experiments.quick.quick_values`)."""
    given = {"seeds": seeds, "total_steps": total_steps, "out_dir": out_dir}
    values = quick_values({"seeds": None, "out_dir": "results"}, {k: v for k, v in given.items() if v is not None},
                          quick={"seeds": list(QUICK_SEEDS), "out_dir": QUICK_RESULTS, **QUICK_BUDGET})
    seeds, out_dir = values.pop("seeds"), values.pop("out_dir")
    return seeds, values, out_dir


def _grid_configs(names: Sequence[str], seeds: Sequence[int] | None, overrides: dict[str, Any],
                  env_id: str | None) -> list[TrainConfig]:
    """The configs of experiments ``names`` with ``overrides``; only those on ``env_id`` if given."""
    configs = [c for n in names for c in experiment_configs(n, seeds, **overrides)]
    if env_id is not None:
        choice("env_id", env_id, sorted({c.env_id for c in configs}))
        configs = [c for c in configs if c.env_id == env_id]
    return configs


def _run_then_tabulate(configs: Sequence[TrainConfig], tables: Sequence[str], out_dir: str | os.PathLike,
                       jobs: int | None, progress: bool, ray: RayOptions | None) -> list[Path]:
    """:func:`run_configs`, then the tables and figures of experiments ``tables`` (also when runs failed or
    Ctrl-C stopped the grid; not after SIGTERM, which exits at once with code 143)."""
    try:
        paths = run_configs(configs, out_dir, jobs=jobs, progress=progress, ray=ray)
    except KeyboardInterrupt as err:
        if str(err):
            print(f"\n{err}", file=sys.stderr)
        if getattr(err, "signum", signal.SIGINT) == signal.SIGTERM:  # exit now, as asked: grace periods are short
            raise SystemExit(128 + signal.SIGTERM) from None
        _write_tables(tables, out_dir)
        raise
    except BaseException:
        _write_tables(tables, out_dir)  # the tables show every finished run, also when some failed
        raise
    _write_tables(tables, out_dir)
    return paths


def _write_tables(names: Sequence[str], out_dir: str | os.PathLike) -> None:
    """The tables and figures of experiments ``names`` from every run file in ``out_dir``."""
    runs = load_runs(out_dir)
    for n in names:
        write_outputs(n, out_dir, runs)
