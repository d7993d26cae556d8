"""One self-describing JSON file per run: its config, versions, machine, curves and timings.

Files are small (a few tens of KB: training statistics are per-interval aggregates, not per-step
logs) and written atomically (temporary file, then rename), so a reader never sees half a file.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import platform
import sys
from dataclasses import dataclass, field
from datetime import datetime, timezone
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

from ddpg_lib.run.files import atomic_write_text
from ddpg_lib.run.tasks import simulator_of

FORMAT_VERSION = 1
TRACKED_PACKAGES = ("ddpg-lib", "numpy", "torch", "gymnasium", "pybullet", "pybullet_envs_gymnasium",
                    "mujoco", "numba")
# Per-interval training statistics, one entry per ``log_every`` steps.
LOG_KEYS = ("step", "critic_loss", "actor_loss", "mean_abs_td", "mean_q", "beta", "steps_per_second",
            "episodes", "episode_return_mean", "episode_return_min", "episode_return_max",
            "episode_length_mean")


def package_versions() -> dict[str, str | None]:
    versions: dict[str, str | None] = {"python": sys.version.split()[0]}
    for name in TRACKED_PACKAGES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = None
    versions["ddpg_lib_commit"] = _git_commit()
    return versions


def _git_commit() -> str | None:
    """The checkout's commit (with ``+dirty`` for uncommitted changes), or None outside a git checkout."""
    import subprocess

    here = Path(__file__).resolve().parents[1]  # the package, ddpg_lib/
    try:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=here, capture_output=True, text=True,
                                timeout=5, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no", "--", "."],
                               cwd=here, capture_output=True, text=True, timeout=5).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None
    return commit + ("+dirty" if dirty else "")


def machine_info() -> dict[str, Any]:
    import torch

    return {"platform": platform.platform(), "processor": platform.processor() or platform.machine(),
            "cpu_count": os.cpu_count(), "torch_threads": torch.get_num_threads(),
            "cuda": torch.cuda.get_device_name(0) if torch.cuda.is_available() else None}


@dataclass
class RunResult:
    """Everything one training run produced. ``eval_returns[k]`` holds all episode returns of the
    evaluation at ``eval_steps[k]``; ``best`` is the report's Table 1 number for this run.

    Run files written since the Hopper measurement also hold, per evaluation and episode, the
    episode length (``eval_lengths``) and the forward distance in metres (``eval_distances``, NaN for
    tasks without one), and per evaluation the mean of each reward part over its episodes
    (``eval_reward_parts``); older files have them empty.
    """

    config: dict[str, Any]
    eval_steps: list[int] = field(default_factory=list)
    eval_returns: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    eval_lengths: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    eval_distances: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    eval_reward_parts: dict[str, list[float]] = field(default_factory=dict)
    log: dict[str, list[float]] = field(default_factory=lambda: {k: [] for k in LOG_KEYS})
    wall_time: float = 0.0
    eval_time: float = 0.0
    status: str = "partial"
    versions: dict[str, Any] = field(default_factory=package_versions)
    machine: dict[str, Any] = field(default_factory=machine_info)
    created: str = field(default_factory=lambda: datetime.now(timezone.utc).isoformat(timespec="seconds"))

    @property
    def seed(self) -> int:
        return int(self.config["seed"])

    @property
    def eval_means(self) -> np.ndarray:
        """Mean return of each evaluation."""
        return self.eval_returns.mean(axis=1) if len(self.eval_steps) else np.zeros(0)

    @property
    def best(self) -> float:
        """Maximum over evaluations of the mean evaluation return (the report's headline metric)."""
        return float(self.eval_means.max()) if len(self.eval_steps) else float("nan")

    @property
    def final(self) -> float:
        """Mean return of the last evaluation (unbiased, unlike the max over evaluations)."""
        return float(self.eval_means[-1]) if len(self.eval_steps) else float("nan")

    def first_step_reaching(self, threshold: float) -> int | None:
        """The first evaluation step whose mean return is at least ``threshold``, or None."""
        hits = np.flatnonzero(self.eval_means >= threshold)
        return int(self.eval_steps[hits[0]]) if hits.size else None

    @property
    def best_index(self) -> int:
        """Index of the evaluation with the highest mean return (the first, on ties)."""
        return int(np.argmax(self.eval_means))

    def add_evaluation(self, step: int, returns: np.ndarray, lengths: np.ndarray | None = None,
                       distances: np.ndarray | None = None,
                       reward_parts: dict[str, np.ndarray] | None = None) -> None:
        """Append one evaluation: its episode returns and, if measured, lengths, distances and parts."""
        self.eval_returns = _append_row(self.eval_returns, returns)
        if lengths is not None:
            self.eval_lengths = _append_row(self.eval_lengths, lengths)
        if distances is not None:
            self.eval_distances = _append_row(self.eval_distances, distances)
        for name, values in (reward_parts or {}).items():
            self.eval_reward_parts.setdefault(name, []).append(float(np.mean(values)))
        self.eval_steps.append(int(step))

    # -- files ---------------------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        return {"format_version": FORMAT_VERSION, "status": self.status, "created": self.created,
                "simulator": simulator_of(self.config["env_id"]), "config": self.config,
                "best": self.best, "final": self.final,
                "eval_steps": self.eval_steps,
                "eval_returns": self.eval_returns.tolist(),
                "eval_lengths": self.eval_lengths.astype(np.int64).tolist(),
                "eval_distances": self.eval_distances.tolist(),
                "eval_reward_parts": self.eval_reward_parts,
                "log": {k: list(vals) for k, vals in self.log.items()},
                "wall_time": round(self.wall_time, 2), "eval_time": round(self.eval_time, 2),
                "versions": self.versions, "machine": self.machine}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> RunResult:
        return cls(config=data["config"], eval_steps=[int(s) for s in data["eval_steps"]],
                   eval_returns=_matrix(data["eval_returns"]),
                   eval_lengths=_matrix(data.get("eval_lengths", [])),
                   eval_distances=_matrix(data.get("eval_distances", [])),
                   eval_reward_parts={k: [float(x) for x in v] for k, v in data.get("eval_reward_parts", {}).items()},
                   log={k: list(v) for k, v in data["log"].items()},
                   wall_time=float(data["wall_time"]), eval_time=float(data.get("eval_time", 0.0)),
                   status=data["status"], versions=data["versions"], machine=data["machine"],
                   created=data["created"])

    def save(self, path: str | os.PathLike) -> Path:
        """Write the run to ``path`` atomically (a temporary file in the same folder, then a rename),
        with a sha256 checksum of its content that :meth:`load` verifies."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        data = self.to_dict()
        data["sha256"] = content_digest(data)
        atomic_write_text(path, json.dumps(data, indent=1, allow_nan=True) + "\n")
        return path

    @classmethod
    def load(cls, path: str | os.PathLike) -> RunResult:
        """Read a run file; ``ValueError`` naming the file if it is not one, is of another format
        version, has no checksum or fails it (every run file of this format is written with one), or
        holds values no run can have (:func:`check_run_data`)."""
        try:
            data = _read_json(path)
            if data.get("format_version") != FORMAT_VERSION:
                raise ValueError(f"format version {data.get('format_version')!r}, this library reads {FORMAT_VERSION}")
            stored = data.pop("sha256", None)
            if stored is None:
                raise ValueError("no sha256 checksum, so its content cannot be verified (every run file of format "
                                 f"{FORMAT_VERSION} is written with one); train the run again for a verified file")
            if stored != content_digest(data):
                raise ValueError("checksum mismatch: the file was changed or is corrupted")
            check_run_data(data)
            run = cls.from_dict(data)
        except (ValueError, KeyError, TypeError, OverflowError, RecursionError) as err:
            raise ValueError(f"{path}: not a readable run file ({type(err).__name__}: {err})") from None
        return run

    def summary(self) -> str:
        c = self.config
        first = self.first_step_reaching(1000.0) if "Pendulum" in c["env_id"] else None
        lines = [f"{c['env_id']}  algo={c['algo']}  beta={c['beta_schedule']}  seed={c['seed']}  "
                 f"status={self.status}",
                 f"evaluations: {len(self.eval_steps)} (every {c['eval_every']} steps x "
                 f"{c['eval_episodes']} episodes)",
                 f"best mean return: {self.best:.1f}   final: {self.final:.1f}",
                 f"wall time: {self.wall_time / 60:.1f} min"]
        if first is not None:
            lines.append(f"first reached 1000 at step {first}")
        return "\n".join(lines)


def _append_row(matrix: np.ndarray, row: np.ndarray) -> np.ndarray:
    row = np.asarray(row, dtype=np.float64)[None, :]
    return row if matrix.size == 0 else np.vstack([matrix, row])


def _matrix(rows: list) -> np.ndarray:
    """A JSON list of rows as a float64 matrix; an empty list as a (0, 0) one. ``None`` (JSON's NaN
    stand-in in some writers) becomes NaN."""
    out = np.asarray(rows, dtype=np.float64)
    return out if out.size else np.zeros((0, 0))


def content_digest(data: dict[str, Any]) -> str:
    """sha256 of a run file's content in canonical JSON (sorted keys), the checksum field excluded."""
    canonical = json.dumps({k: v for k, v in data.items() if k != "sha256"}, sort_keys=True, allow_nan=True)
    return hashlib.sha256(canonical.encode()).hexdigest()


# -- what a run file may hold ---------------------------------------------------------------------------
STATUSES = ("partial", "complete")
# Config fields every run file has named since the first (later fields take their defaults when missing).
REQUIRED_CONFIG = ("env_id", "algo", "seed", "beta_schedule", "total_steps", "eval_every", "eval_episodes")


def _read_json(path: str | os.PathLike) -> dict[str, Any]:
    """The JSON object in ``path`` (``ValueError`` if it holds something else, ``RecursionError`` if
    nested too deeply; ``OSError`` as ``open`` raises it)."""
    with open(path, encoding="utf-8") as f:
        data = json.load(f)
    if not isinstance(data, dict):
        raise ValueError("the file holds no JSON object")
    return data


def check_run_data(data: dict[str, Any]) -> None:
    """Raise ``ValueError`` naming the field where a run file's content is not what training writes:
    the status, a valid config, evaluation steps that increase on the config's schedule within
    ``total_steps``, finite returns with one row per evaluation (lengths, distances and reward parts of
    the same shapes), a log of equal-length number columns, and non-negative finite timings."""
    from ddpg_lib.run.config import TrainConfig

    if data.get("status") not in STATUSES:
        raise ValueError(f"status must be one of {list(STATUSES)}, got {data.get('status')!r}")
    if not isinstance(data.get("config"), dict):
        raise ValueError(f"config must be a JSON object, got {data.get('config')!r}")
    missing = [k for k in REQUIRED_CONFIG if k not in data["config"]]
    if missing:
        raise ValueError(f"config lacks {missing}, which every run file names")
    try:
        config = TrainConfig.from_dict(data["config"])
    except (ValueError, TypeError) as err:
        raise ValueError(f"config: {err}") from None
    steps = _check_eval_steps(data.get("eval_steps"), config.total_steps, config.eval_every)
    returns = _number_rows("eval_returns", data.get("eval_returns"), len(steps))
    if not np.isfinite(returns).all():
        raise ValueError("eval_returns must be finite, got NaN or infinity")
    _check_measurements(data, returns.shape, len(steps))
    _check_log(data.get("log"), config.total_steps)
    for name in ("wall_time", "eval_time"):
        value = data.get(name, 0.0)
        if not _is_number(value) or not math.isfinite(value) or value < 0:
            raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
    for name, kind in (("versions", dict), ("machine", dict), ("created", str)):
        if not isinstance(data.get(name), kind):
            raise ValueError(f"{name} must be a JSON {'object' if kind is dict else 'string'}, got {data.get(name)!r}")


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _check_eval_steps(steps: Any, total_steps: int, every: int) -> list[int]:
    """``steps`` if it is a list of integers that increase, each a multiple of ``every`` or ``total_steps``."""
    if not isinstance(steps, list) or not all(isinstance(s, int) and not isinstance(s, bool) for s in steps):
        raise ValueError(f"eval_steps must be a list of integers, got {str(steps)[:80]}")
    if any(b <= a for a, b in zip(steps, steps[1:])):
        raise ValueError("eval_steps must increase from one evaluation to the next")
    off = [s for s in steps if not 0 < s <= total_steps or (s % every and s != total_steps)]
    if off:
        raise ValueError(f"eval_steps must be multiples of eval_every={every} in [1, total_steps={total_steps}] "
                         f"(or total_steps itself), got {off[0]}")
    return steps


def _number_rows(name: str, rows: Any, count: int) -> np.ndarray:
    """``rows`` as a ``(count, width)`` float64 matrix if it is ``count`` lists of ``width >= 1``
    numbers each (NaN and infinity pass here); an empty list for ``count = 0``."""
    if not isinstance(rows, list) or len(rows) != count:
        got = f"{len(rows)} rows" if isinstance(rows, list) else repr(rows)[:80]
        raise ValueError(f"{name} must have one row per evaluation ({count}), got {got}")
    widths = {len(row) if isinstance(row, list) else -1 for row in rows}
    if len(widths) > 1 or widths & {-1, 0}:
        raise ValueError(f"{name} must be rows of one length >= 1, got rows of lengths {sorted(widths)}")
    if not all(_is_number(x) for row in rows for x in row):
        raise ValueError(f"{name} must hold numbers only")
    return np.asarray(rows, dtype=np.float64).reshape(count, -1) if count else np.zeros((0, 0))


def _check_measurements(data: dict[str, Any], shape: tuple[int, ...], count: int) -> None:
    """Episode lengths (integers >= 0) and forward distances (finite or NaN, for tasks without one)
    absent, empty or of the returns' ``shape``; each reward part one finite number per evaluation."""
    for name in ("eval_lengths", "eval_distances"):
        rows = data.get(name, [])
        if rows == []:
            continue
        values = _number_rows(name, rows, count)
        if values.shape != shape:
            raise ValueError(f"{name} must have the shape of eval_returns {shape}, got {values.shape}")
        if np.isinf(values).any() or (name == "eval_lengths" and not _whole_non_negative(values)):
            raise ValueError(f"{name} holds a value no episode can have")
    parts = data.get("eval_reward_parts", {})
    if not isinstance(parts, dict):
        raise ValueError(f"eval_reward_parts must be a JSON object, got {parts!r}"[:120])
    for part, values in parts.items():
        if not isinstance(values, list) or len(values) != count or not all(
                _is_number(v) and math.isfinite(v) for v in values):
            raise ValueError(f"eval_reward_parts[{part!r}] must be one finite number per evaluation ({count})")


def _whole_non_negative(values: np.ndarray) -> bool:
    return bool(np.isfinite(values).all() and (values >= 0).all() and (values == np.round(values)).all())


def _check_log(log: Any, total_steps: int) -> None:
    """The log: lists of numbers of one length (NaN where an interval had nothing), its steps finite,
    increasing and within ``total_steps``."""
    if not isinstance(log, dict) or not all(isinstance(v, list) for v in log.values()):
        raise ValueError("log must be a JSON object of lists")
    if len({len(v) for v in log.values()}) > 1:
        raise ValueError("log columns must have one length")
    if not all(_is_number(x) for column in log.values() for x in column):
        raise ValueError("log must hold numbers only")
    steps = np.asarray(log.get("step", []), dtype=np.float64)
    if not (np.isfinite(steps).all() and (np.diff(steps) > 0).all() and ((steps > 0) & (steps <= total_steps)).all()):
        raise ValueError(f"log steps must be finite, increasing and in [1, total_steps={total_steps}]")
