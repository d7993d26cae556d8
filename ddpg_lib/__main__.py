"""Command line: ``python -m ddpg_lib {train,show,reproduce,report} ...``; ``--help`` on each.

With ``DDPG_LIB_QUICK=1`` every command runs a shortened version (small step budgets, one seed),
which is what CI executes; a value given explicitly (a flag) still wins. ``train`` and ``reproduce``
write run files in one layout, ``OUT/runs/<run id>.json``, which ``report OUT`` reads.
"""

from __future__ import annotations

import argparse
import dataclasses
import re
import shlex
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ddpg_lib.experiments import GridIncomplete
from ddpg_lib.experiments.quick import QUICK_RUN, quick_values
from ddpg_lib.run.config import PRESETS, TrainConfig, field_docs, with_preset
from ddpg_lib.run.run_files import RUNS_FOLDER, RunFiles
from ddpg_lib.run.tasks import SIMULATORS

RUNS_DIR = Path(RUNS_FOLDER)  # where ``train`` writes by default (``--out .``), and where ``show`` looks up a run id
QUICK_PRECEDENCE = ("The config: the defaults, then --preset, then in quick mode (DDPG_LIB_QUICK=1) the quick run's "
                    f"values ({', '.join(f'{k} {v}' for k, v in QUICK_RUN.items())}), then every flag given "
                    "explicitly.")


class UsageError(ValueError):
    """A bad command-line value: reported as one line, not a traceback."""


def _bool(text: str) -> bool:
    lowered = text.lower()
    if lowered in ("1", "true", "yes", "on"):
        return True
    if lowered in ("0", "false", "no", "off"):
        return False
    raise argparse.ArgumentTypeError(f"expected true or false, got {text!r}")


def _add_config_flags(parser: argparse.ArgumentParser) -> None:
    docs = field_docs()
    group = parser.add_argument_group("training config (defaults: the report's protocol)")
    for f in dataclasses.fields(TrainConfig):
        default = f.default
        kind = _bool if isinstance(default, bool) else type(default)
        group.add_argument("--" + f.name.replace("_", "-"), dest=f.name, type=kind, default=None,
                           metavar=kind.__name__.upper() if kind is not _bool else "BOOL",
                           help=f"{docs.get(f.name, '')} (default: {default})")


def _config_from_args(args: argparse.Namespace) -> TrainConfig:
    """The defaults, then ``--preset``, then (in quick mode) :data:`~ddpg_lib.experiments.quick.QUICK_RUN`,
    then every flag given explicitly (:func:`~ddpg_lib.experiments.quick.quick_values`)."""
    explicit = {f.name: getattr(args, f.name) for f in dataclasses.fields(TrainConfig)
                if getattr(args, f.name) is not None}
    try:
        return with_preset(args.preset, **quick_values(explicit=explicit))
    except (ValueError, TypeError) as err:
        raise UsageError(str(err)) from None


def _parse_seeds(text: str) -> list[int]:
    """``0,1,2`` or ``0-9`` or a mix: ``0-2,5``."""
    seeds: list[int] = []
    try:
        for part in text.split(","):
            lo, _, hi = part.partition("-")
            seeds.extend(range(int(lo), int(hi) + 1) if hi else [int(lo)])
    except ValueError:
        raise argparse.ArgumentTypeError(f"seeds must look like 0,1,2 or 0-9, got {text!r}") from None
    if not seeds or min(seeds) < 0:
        raise argparse.ArgumentTypeError(f"seeds must be non-negative integers, got {text!r}")
    return sorted(set(seeds))


def build_parser() -> argparse.ArgumentParser:
    """The parser of every command (``train``, ``show``, ``reproduce``, ``report``)."""
    parser = argparse.ArgumentParser(prog="python -m ddpg_lib", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    _add_train_parser(sub)
    _add_show_parser(sub)
    _add_reproduce_parser(sub)
    p = sub.add_parser("report", help="rebuild tables and figures from existing run files")
    p.add_argument("out", type=Path, nargs="?", default=Path("results"),
                   help="results folder, with its run files in OUT/runs/ (default: results)")
    return parser


def _add_train_parser(sub: Any) -> None:
    """``train``: every config field as a flag, ``--preset``, where the run file goes, resume or overwrite."""
    p = sub.add_parser("train", help="train one run and write its run file", epilog=QUICK_PRECEDENCE,
                       description="Train DDPG or DDPG+PER with the report's protocol; writes one JSON run file, "
                                   f"OUT/{RUNS_DIR}/<run id>.json, as reproduce does (and a checkpoint beside it "
                                   "while running).")
    _add_config_flags(p)
    p.add_argument("--preset", choices=sorted(PRESETS), default=None,
                   help="start from a named set of field values (td3-repo: the report's likely code path, "
                        "see the book's td3-repo page); flags given explicitly win")
    p.add_argument("--out", type=Path, default=Path("."),
                   help=f"results folder: the run file goes to OUT/{RUNS_DIR}/<run id>.json, where report OUT "
                        f"finds it (default: ., so {RUNS_DIR}/<run id>.json)")
    p.add_argument("--resume", action="store_true", help="continue from the checkpoint beside the run file")
    p.add_argument("--overwrite", action="store_true",
                   help="train afresh even if a finished run file or a checkpoint exists (they are replaced)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def _add_show_parser(sub: Any) -> None:
    """``show``: a run file, a run id or a folder, and where its plot goes."""
    p = sub.add_parser("show", help="summarise a run file and save its learning curve as PNG")
    p.add_argument("run_file", type=Path,
                   help=f"a run file; a run id (the file's name without .json, looked up in {RUNS_DIR}/); "
                        f"or a folder, for its newest run file (in its {RUNS_DIR}/ if it has one)")
    p.add_argument("--png", type=Path, default=None,
                   help="where to save the plot (default: <run id>.png in the current folder)")


def _add_reproduce_parser(sub: Any) -> None:
    """``reproduce``: an experiment, its seeds and budget, where it runs (processes or Ray) and writes."""
    from ddpg_lib.experiments import EXPERIMENTS

    p = sub.add_parser("reproduce", help="rerun one of the report's experiments",
                       description="Experiments: " + "; ".join(f"{e.name}: {e.description}"
                                                               for e in EXPERIMENTS.values())
                       + "; all: table1 and figure1 (figure2 shares table1's runs). In quick mode "
                       "(DDPG_LIB_QUICK=1) only the budget changes, with seed 0 alone, in results_quick/; "
                       "--seeds, --total-steps and --out, where given, win.")
    p.add_argument("name", choices=sorted(EXPERIMENTS) + ["all"])
    p.add_argument("--seeds", type=_parse_seeds, default=None, help="e.g. 0,1,2 (default) or 0-9")
    p.add_argument("--total-steps", type=int, default=None, help="steps per run (default: 100000)")
    p.add_argument("--jobs", type=int, default=None, help="runs in parallel (default: number of cores)")
    p.add_argument("--simulator", choices=SIMULATORS, default="pybullet",
                   help="pybullet (the report's tasks, default) or mujoco (the experiment's <name>_mujoco twin "
                        "on InvertedPendulum-v5 and Hopper-v5, the tasks Colab runs)")
    p.add_argument("--env-id", default=None, help="only the runs on this one of the experiment's tasks")
    p.add_argument("--out", type=Path, default=Path("results"), help="results folder (default: results)")
    p.add_argument("--no-progress", action="store_true")
    p.add_argument("--ray", nargs="?", const="local", default=None, metavar="ADDRESS",
                   help="run each run as a task on a Ray cluster at ADDRESS (without one: a local Ray); "
                        'needs pip install "ddpg-lib[ray]"')
    p.add_argument("--checkpoint-dir", default=None,
                   help="with --ray: a folder every worker sees, so a retried run resumes from its checkpoint")
    p.add_argument("--retries", type=int, default=2, help="with --ray: retries of a failed run (default: 2)")
    p.add_argument("--gpus-per-run", type=float, default=0.0, help="with --ray: GPU share of each run")


def show_command(run_file: Path) -> str:
    """The command line that shows ``run_file``, quoted for a POSIX shell (``train`` prints it)."""
    return f"python -m ddpg_lib show {shlex.quote(str(run_file))}"


def resolve_run_file(spec: Path, runs_dir: Path = RUNS_DIR) -> Path:
    """The run file ``show`` reads for ``spec``: a run file as given; for a folder, its newest ``*.json``
    (by modification time; in its ``runs/`` if it has one, as ``train --out`` writes); for a run id,
    ``<spec>.json``, or ``runs_dir/<spec>.json`` if it has no folder."""
    if spec.is_dir():
        folder = spec / RUNS_FOLDER if (spec / RUNS_FOLDER).is_dir() else spec
        files = sorted(folder.glob("*.json"), key=lambda f: (f.stat().st_mtime, f.name))
        if not files:
            raise UsageError(f"run_file: no run files (*.json) in the folder {spec}")
        return files[-1]
    candidates = [spec, spec.with_name(spec.name + ".json")]
    if spec.parent == Path("."):
        candidates.append(runs_dir / (spec.name + ".json"))
    for candidate in candidates:
        if candidate.is_file():
            return candidate
    raise UsageError(f"run_file: no such file {spec} (give a run file, a run id or a folder of run files)")


def _train(args: argparse.Namespace) -> int:
    from ddpg_lib.experiments import run_id

    config = _config_from_args(args)
    if args.out.exists() and not args.out.is_dir():
        raise UsageError(f"--out: {args.out} is a file, not a folder")
    files = RunFiles.in_results(args.out, run_id(config))  # the layout reproduce writes
    from ddpg_lib.experiments.locks import lock_owner, run_lock

    with run_lock(files.run_file) as mine:  # the per-run lock reproduce takes: one process trains a run at a time
        if not mine:
            owner = lock_owner(files.run_file)
            who = owner.describe() if owner is not None else "owner unknown"
            raise UsageError(f"{files.run_file} is being trained by another process ({who}): wait for it, or "
                             "stop that process")
        return _train_locked(args, config, files)


def _train_locked(args: argparse.Namespace, config: TrainConfig, files: RunFiles) -> int:
    """``train`` of ``config`` into ``files`` while holding its lock; Ctrl-C exits 130, SIGTERM 143."""
    import signal

    from ddpg_lib.run.run_files import finished_run

    path = files.run_file
    if args.resume and not args.overwrite and finished_run(config, path) is not None:
        print(f"{path} is already a finished run with this config: nothing to do")
        print(f"see it with: {show_command(path)}")
        return 0
    if args.resume and not args.overwrite and not files.checkpoint.exists():
        print(f"--resume: no checkpoint at {files.checkpoint}; starting afresh", file=sys.stderr)
    from ddpg_lib.run.training import train  # torch and the simulator load here

    try:
        run = train(config, run_path=path, resume=args.resume, progress=not args.no_progress,
                    overwrite=args.overwrite)
    except KeyboardInterrupt as err:  # 128 + the signal, as a shell reports it: SIGINT 130, SIGTERM 143
        signum = getattr(err, "signum", signal.SIGINT)
        print(f"\ninterrupted by {signal.Signals(signum).name}; checkpoint at {files.checkpoint}; "
              "continue with the same command plus --resume", file=sys.stderr)
        return 128 + signum
    print(run.summary())
    print(f"run file: {path}")
    print(f"next: {show_command(path)}")
    return 0


def _show(args: argparse.Namespace) -> int:
    from ddpg_lib.experiments.plotting import plot_run
    from ddpg_lib.run.results import RunResult

    run_file = resolve_run_file(args.run_file)
    run = RunResult.load(run_file)
    if run_file != args.run_file:
        print(f"run file: {run_file}")
    print(run.summary())
    png = args.png or Path(run_file.stem + ".png")  # where the user is, never inside the results
    if not png.parent.is_dir():
        raise UsageError(f"--png: no such folder {png.parent}")
    plot_run(run).savefig(png, dpi=110, bbox_inches="tight")
    print(f"learning curve: {png}")
    return 0


def _reproduce(args: argparse.Namespace) -> int:
    from ddpg_lib.experiments import reproduce

    if args.jobs is not None and args.jobs < 1:
        raise UsageError(f"--jobs must be >= 1, got {args.jobs}")
    if args.total_steps is not None and args.total_steps < 1:
        raise UsageError(f"--total-steps must be >= 1, got {args.total_steps}")
    ray = None
    if args.ray is not None:
        from ddpg_lib.experiments.ray_runner import RayOptions

        if args.retries < 0:
            raise UsageError(f"--retries must be >= 0, got {args.retries}")
        ray = RayOptions(address=None if args.ray == "local" else args.ray, checkpoint_dir=args.checkpoint_dir,
                         retries=args.retries, gpus_per_run=args.gpus_per_run)
    elif args.checkpoint_dir is not None:
        raise UsageError("--checkpoint-dir goes with --ray (without Ray, checkpoints live beside the run files)")
    reproduce(args.name, seeds=args.seeds, total_steps=args.total_steps, jobs=args.jobs, out_dir=args.out,
              progress=not args.no_progress, ray=ray, simulator=args.simulator, env_id=args.env_id)
    return 0


def _report(args: argparse.Namespace) -> int:
    from ddpg_lib.experiments import report

    if not args.out.is_dir():
        raise UsageError(f"out: no such folder {args.out}")
    report(args.out)
    return 0


def _join_negative_values(argv: Sequence[str]) -> list[str]:
    """``--actor-lr -1e-3`` -> ``--actor-lr=-1e-3``: argparse would take ``-1e-3`` for an option, so
    the value's own check can say what is wrong with it."""
    out: list[str] = []
    for token in argv:
        if out and out[-1].startswith("--") and "=" not in out[-1] and _NEGATIVE_NUMBER.match(token):
            out[-1] = f"{out[-1]}={token}"
        else:
            out.append(token)
    return out


_NEGATIVE_NUMBER = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$|^-inf$|^-nan$", re.IGNORECASE)


def main(argv: Sequence[str] | None = None) -> int:
    """Run one command; every failure is one line on stderr naming what is wrong, exit code 2."""
    parser = build_parser()
    args = parser.parse_args(_join_negative_values(sys.argv[1:] if argv is None else argv))
    handlers = {"train": _train, "show": _show, "reproduce": _reproduce, "report": _report}
    try:
        return handlers[args.command](args)
    except (UsageError, ImportError, ValueError, TypeError, FileExistsError, FloatingPointError,
            GridIncomplete) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    except OSError as err:  # permissions, a full disk, a missing folder: name the file
        where = f" ({err.filename})" if err.filename else ""
        print(f"error: {err.strerror or err}{where}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
