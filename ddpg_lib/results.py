"""One self-describing JSON file per run: its config, versions, machine, curves and timings.

Files are small (a few tens of KB: training statistics are per-interval aggregates, not per-step
logs) and written atomically (temporary file, then rename), so a reader never sees half a file.
"""

from __future__ import annotations

import hashlib
import json
import os
import platform
from dataclasses import dataclass, field
from datetime import datetime, timezone
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

from ddpg_lib.files import atomic_write_text
from ddpg_lib.tasks import simulator_of

FORMAT_VERSION = 1
TRACKED_PACKAGES = ("ddpg-lib", "numpy", "torch", "gymnasium", "pybullet", "pybullet_envs_gymnasium",
                    "mujoco", "numba")
# Per-interval training statistics, one entry per ``log_every`` steps.
LOG_KEYS = ("step", "critic_loss", "actor_loss", "mean_abs_td", "mean_q", "beta", "steps_per_second",
            "episodes", "episode_return_mean", "episode_return_min", "episode_return_max",
            "episode_length_mean")


def package_versions() -> dict[str, str | None]:
    import sys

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

    here = Path(__file__).resolve().parent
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
        version, or fails its checksum (files written before checksums existed have none)."""
        try:
            with open(path, encoding="utf-8") as f:
                data = json.load(f)
            if not isinstance(data, dict):
                raise ValueError("the file holds no JSON object")
            if data.get("format_version") != FORMAT_VERSION:
                raise ValueError(f"format version {data.get('format_version')!r}, this library reads {FORMAT_VERSION}")
            stored = data.pop("sha256", None)
            if stored is not None and stored != content_digest(data):
                raise ValueError("checksum mismatch: the file was changed or is corrupted")
            return cls.from_dict(data)
        except (ValueError, KeyError, TypeError) as err:  # JSON and UTF-8 errors are ValueErrors
            raise ValueError(f"{path}: not a readable run file ({type(err).__name__}: {err})") from None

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
