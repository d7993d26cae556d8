"""Nothing silently wrong in files, round two: a run file is checked for what no run can hold, also behind a
valid checksum; every committed run file carries its checksum; ``report`` skips and names whatever it cannot
trust; a checkpoint is checked for what no run can reach before it is resumed; writes fail early and name
their file; execution-only settings do not block ``--resume`` and do not make a finished run undone (one
rule for both)."""

from __future__ import annotations

import dataclasses
import errno
import json
import os
import re
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from ddpg_lib import RunResult, TrainConfig, train
from ddpg_lib.__main__ import main
from ddpg_lib.experiments import load_runs, run_file_path, write_outputs
from ddpg_lib.experiments.running import is_done
from ddpg_lib.run.checkpoint import check_training_state, load_checkpoint, save_checkpoint
from ddpg_lib.run.config import EXECUTION_FIELDS, computation_differences
from ddpg_lib.run.results import content_digest

REPO = Path(__file__).resolve().parent.parent
PENDULUM, HOPPER = "InvertedPendulumBulletEnv-v0", "HopperBulletEnv-v0"


def fake_run(config: TrainConfig, means=(100.0, 300.0, 200.0), episodes: int = 3) -> RunResult:
    """A complete run of ``config`` with one evaluation every ``eval_every`` steps, ``episodes`` each."""
    run = RunResult(config=config.to_dict(), status="complete")
    for k, m in enumerate(means):
        returns = np.linspace(m - 1.0, m + 1.0, episodes)
        run.add_evaluation(config.eval_every * (k + 1), returns, np.full(episodes, 1000), np.full(episodes, np.nan),
                           {"alive": np.full(episodes, m / 2)})
    for key in run.log:
        run.log[key] = [1000.0, 2000.0] if key == "step" else [0.5, float("nan")]
    return run


def write_forged(path: Path, data: dict) -> Path:
    """``data`` as a run file with a valid checksum: what a hand edit that re-checksums leaves."""
    data = {k: v for k, v in data.items() if k != "sha256"}
    data["sha256"] = content_digest(data)
    path.write_text(json.dumps(data, indent=1, allow_nan=True))
    return path


@pytest.fixture
def good(tmp_path) -> Path:
    return fake_run(TrainConfig(total_steps=6000)).save(tmp_path / "good.json")


def _set(path: str, value):
    """An edit that sets ``data[k1][k2]...`` (keys separated by ``/``; integers index lists)."""
    def edit(data):
        *parents, last = [int(k) if k.isdigit() else k for k in path.split("/")]
        target = data
        for key in parents:
            target = target[key]
        target[last] = value
    return edit


# (edit, a word the error must contain): each is a file whose checksum is valid and whose content no run writes
FORGERIES = {
    "nan return": (_set("eval_returns/0/1", float("nan")), "eval_returns"),
    "infinite return": (_set("eval_returns/2/0", float("inf")), "eval_returns"),
    "null return": (_set("eval_returns/1/1", None), "eval_returns"),
    "string return": (_set("eval_returns/1/1", "100.0"), "eval_returns"),
    "ragged returns": (lambda d: d["eval_returns"][1].pop(), "eval_returns"),
    "a row too few": (lambda d: d["eval_returns"].pop(), "eval_returns"),
    "steps going back": (_set("eval_steps", [2000, 1000, 3000]), "eval_steps"),
    "a step twice": (_set("eval_steps", [1000, 1000, 2000]), "eval_steps"),
    "step beyond total_steps": (_set("eval_steps", [2000, 4000, 8000]), "eval_steps"),
    "step zero": (_set("eval_steps", [0, 2000, 4000]), "eval_steps"),
    "negative step": (_set("eval_steps", [-300, 2000, 4000]), "eval_steps"),
    "infinite step": (_set("eval_steps/2", float("inf")), "eval_steps"),
    "float step": (_set("eval_steps/2", 6000.0), "eval_steps"),
    "boolean step": (_set("eval_steps/0", True), "eval_steps"),
    "step off the schedule": (_set("eval_steps/1", 3999), "eval_steps"),
    "negative length": (_set("eval_lengths/0/0", -5), "eval_lengths"),
    "fractional length": (_set("eval_lengths/0/0", 10.5), "eval_lengths"),
    "lengths of another shape": (lambda d: d["eval_lengths"].pop(), "eval_lengths"),
    "infinite distance": (_set("eval_distances/0/0", float("inf")), "eval_distances"),
    "reward part per episode": (_set("eval_reward_parts/alive", [1.0, 2.0]), "eval_reward_parts"),
    "nan reward part": (_set("eval_reward_parts/alive/0", float("nan")), "eval_reward_parts"),
    "log columns of two lengths": (lambda d: d["log"]["critic_loss"].append(1.0), "log"),
    "log step nan": (_set("log/step/1", float("nan")), "log steps"),
    "log steps going back": (_set("log/step", [2000.0, 1000.0]), "log steps"),
    "text in the log": (_set("log/actor_loss/0", "0.5"), "log"),
    "negative wall time": (_set("wall_time", -1.0), "wall_time"),
    "nan eval time": (_set("eval_time", float("nan")), "eval_time"),
    "unknown status": (_set("status", "done"), "status"),
    "seed as text": (_set("config/seed", "0"), "seed"),
    "gamma as a list": (_set("config/gamma", [0.99]), "gamma"),
    "unknown config field": (_set("config/learning_rate", 0.1), "learning_rate"),
    "empty config": (_set("config", {}), "config lacks"),
    "config not an object": (_set("config", "default"), "config"),
    "versions not an object": (_set("versions", None), "versions"),
    "created as a number": (_set("created", 20261214), "created"),
}


@pytest.mark.parametrize("forgery", sorted(FORGERIES))
def test_a_run_file_no_run_writes_is_refused_behind_a_valid_checksum(good, forgery):
    edit, word = FORGERIES[forgery]
    data = json.loads(good.read_text())
    edit(data)
    forged = write_forged(good, data)
    with pytest.raises(ValueError, match=word) as caught:
        RunResult.load(forged)
    assert str(forged) in str(caught.value)


def test_a_run_file_without_its_checksum_is_refused_naming_it(good, capsys):
    data = json.loads(good.read_text())
    del data["sha256"]
    good.write_text(json.dumps(data, indent=1))
    with pytest.raises(ValueError, match="no sha256 checksum") as caught:
        RunResult.load(good)
    assert str(good) in str(caught.value)
    (good.parent / "runs").mkdir()
    in_results = shutil.copy(good, good.parent / "runs" / good.name)
    assert load_runs(good.parent) == []  # report leaves it out, naming it
    assert str(in_results) in capsys.readouterr().err
    assert main(["show", str(good), "--png", str(good.parent / "x.png")]) == 2
    err = capsys.readouterr().err.strip()
    assert "no sha256 checksum" in err and str(good) in err and "\n" not in err and not (good.parent / "x.png").exists()


def test_every_committed_run_file_carries_a_valid_checksum():
    files = sorted((REPO / "results" / "runs").glob("*.json"))
    assert len(files) >= 120
    unchecked = [f.name for f in files if "sha256" not in json.loads(f.read_text())]
    assert unchecked == []
    for f in files:
        RunResult.load(f)  # valid checksum and content


def test_a_nan_run_is_left_out_of_the_table_and_named(tmp_path, capsys, monkeypatch):
    monkeypatch.delenv("DDPG_LIB_QUICK", raising=False)
    for algo in ("ddpg", "ddpg_per"):
        for seed in range(3):
            config = TrainConfig(env_id=PENDULUM, algo=algo, seed=seed)
            fake_run(config, means=[200.0 * (seed + 1), 900.0]).save(run_file_path(config, tmp_path))
    poisoned = run_file_path(TrainConfig(env_id=PENDULUM, algo="ddpg", seed=1), tmp_path)
    data = json.loads(poisoned.read_text())
    data["eval_returns"][1][0] = float("nan")  # one NaN evaluation return, checksum recomputed
    write_forged(poisoned, data)
    folder = write_outputs("table1", tmp_path, verbose=False)
    table = (folder / "table.md").read_text()
    assert "nan" not in table.lower() and "| 2 / 3 |" in table
    assert poisoned.name in capsys.readouterr().err


# -- report survives odd entries --------------------------------------------------------------------------
def _dangling_link(folder: Path) -> None:
    (folder / "dangling.json").symlink_to(folder / "nowhere.json")


def _folder(folder: Path) -> None:
    (folder / "folder.json").mkdir()
    (folder / "folder.json" / "inside.json").write_text("{}")


def _pipe(folder: Path) -> None:
    os.mkfifo(folder / "pipe.json")  # opening it would wait for a writer forever


def _link_to_folder(folder: Path) -> None:
    (folder / "sub").mkdir()
    (folder / "linked.json").symlink_to(folder / "sub")


def _forged(edit):
    def make(folder: Path) -> None:
        data = json.loads((folder / "good0.json").read_text())
        edit(data)
        write_forged(folder / "forged.json", data)
    return make


def _deeply_nested(folder: Path) -> None:
    (folder / "nested.json").write_text("[" * 100_000 + "]" * 100_000)


def _huge_number(folder: Path) -> None:
    text = re.sub(r'("eval_steps": \[\s*)\d+', r"\g<1>1e999", (folder / "good0.json").read_text(), count=1)
    assert "1e999" in text
    (folder / "huge.json").write_text(text)


def _unchecked(folder: Path) -> None:
    data = json.loads((folder / "good0.json").read_text())
    del data["sha256"]
    (folder / "unchecked.json").write_text(json.dumps(data))


ODD_ENTRIES = {
    "dangling symlink": (_dangling_link, "dangling.json"), "folder named .json": (_folder, "folder.json"),
    "named pipe": (_pipe, "pipe.json"), "link to a folder": (_link_to_folder, "linked.json"),
    "infinite step": (_forged(_set("eval_steps/1", float("inf"))), "forged.json"),
    "config field of the wrong type": (_forged(_set("config/batch_size", "64")), "forged.json"),
    "nan return": (_forged(_set("eval_returns/0/0", float("nan"))), "forged.json"),
    "deeply nested JSON": (_deeply_nested, "nested.json"), "a number beyond float": (_huge_number, "huge.json"),
    "no checksum": (_unchecked, "unchecked.json"),
}


@pytest.mark.parametrize("entry", sorted(ODD_ENTRIES))
def test_report_skips_and_names_an_odd_entry_and_loads_the_rest(tmp_path, capsys, entry):
    make, name = ODD_ENTRIES[entry]
    folder = tmp_path / "runs"
    folder.mkdir()
    for seed in range(2):
        fake_run(TrainConfig(seed=seed, total_steps=6000)).save(folder / f"good{seed}.json")
    make(folder)
    runs = load_runs(tmp_path)
    assert sorted(r.seed for r in runs) == [0, 1]
    err = capsys.readouterr().err
    assert name in err and "skipping" in err and "Traceback" not in err


def test_cli_report_with_every_odd_entry_at_once_exits_0(tmp_path, capsys, monkeypatch):
    monkeypatch.delenv("DDPG_LIB_QUICK", raising=False)
    folder = tmp_path / "runs"
    folder.mkdir()
    for seed in range(2):
        config = TrainConfig(algo="ddpg_per", seed=seed)
        fake_run(config, means=[500.0, 800.0]).save(run_file_path(config, tmp_path))
    (folder / "good0.json").write_bytes(run_file_path(TrainConfig(algo="ddpg_per"), tmp_path).read_bytes())
    for make, _ in ODD_ENTRIES.values():
        make(folder)
    assert main(["report", str(tmp_path)]) == 0
    err = capsys.readouterr().err
    assert all(name in err for _, name in ODD_ENTRIES.values())


# -- checkpoints: what no run can reach is refused before it is resumed ------------------------------------
def tiny(**kw) -> TrainConfig:
    base = dict(total_steps=240, eval_every=120, eval_episodes=1, warmup_steps=80, log_every=60,
                buffer_size=500, checkpoint_every=100)
    return TrainConfig(**{**base, **kw})


def _mid_run_checkpoint(folder: Path, config: TrainConfig, at: int = 150) -> Path:
    """The checkpoint a run of ``config`` leaves when interrupted after step ``at``."""
    def interrupt(step, *_):
        if step == at:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        train(config, run_path=folder / "run.json", progress=False, callback=interrupt)
    return folder / "run.ckpt"


@pytest.fixture(scope="module")
def mid_run(tmp_path_factory):
    """A checkpoint of step 150 of a DDPG + PER run, and the uninterrupted run's result."""
    folder = tmp_path_factory.mktemp("mid_run")
    config = tiny(algo="ddpg_per")
    reference = train(config, progress=False)
    return config, _mid_run_checkpoint(folder, config), reference


def _edit_state(key_path: str, change):
    def edit(state):
        *parents, last = key_path.split("/")
        target = state
        for key in parents:
            target = target[int(key)] if isinstance(target, list) else target[key]
        target[last] = change(target[last])
    return edit


def _first_weight(net: str, change):
    def edit(state):
        name = next(iter(state["agent"][net]))
        state["agent"][net][name] = change(state["agent"][net][name].clone())
    return edit


def _optimiser_state(opt: str, key: str, change):
    def edit(state):
        first = next(iter(state["agent"][opt]["state"].values()))
        first[key] = change(first[key].clone())
    return edit


def _nan_at_0(t: torch.Tensor) -> torch.Tensor:
    t.view(-1)[0] = float("nan")
    return t


def _inf_at_0(t: torch.Tensor) -> torch.Tensor:
    t.view(-1)[0] = float("inf")
    return t


# (edit of the saved state, a word the error must contain)
BAD_STATES = {
    "nan actor weight": (_first_weight("actor", _nan_at_0), "actor"),
    "inf critic target weight": (_first_weight("critic_target", _inf_at_0), "critic_target"),
    "actor weight of another shape": (_first_weight("actor", lambda t: t[:, :1].clone()), "size mismatch"),
    "nan in adam's moments": (_optimiser_state("critic_opt", "exp_avg", _nan_at_0), "critic_opt"),
    "adam step count off": (_optimiser_state("actor_opt", "step", lambda t: t + 5), "actor_opt"),
    "actor stepped more than the critic": (lambda s: [v["step"].add_(5) for v in
                                                     s["agent"]["actor_opt"]["state"].values()], "actor_opt"),
    "step -300": (_edit_state("step", lambda s: -300), "step"),
    "step beyond total_steps": (_edit_state("step", lambda s: 10_000), "step"),
    "step moved back": (_edit_state("step", lambda s: s - 20), "store at most"),
    "buffer size off": (_edit_state("buffer/size", lambda n: n - 1), "buffer"),
    "nan observation in the buffer": (_edit_state("buffer/obs", lambda a: np.where(a == a.flat[0], np.nan, a)),
                                      "buffer"),
    "negative priority": (_edit_state("buffer/priorities", lambda p: -p), "priorities"),
    "episode actions off": (_edit_state("episode_actions", lambda a: [*a, np.zeros(1, np.float32)]),
                            "episode_actions"),
    "nan action of the episode": (_edit_state("episode_actions", lambda a: [np.full_like(a[0], np.nan)] + a[1:]),
                                  "episode_actions"),
    "observation of another size": (_edit_state("obs", lambda o: np.append(o, 0.0)), "obs"),
    "nan episode return": (_edit_state("ep_return", lambda r: float("nan")), "ep_return"),
    "an evaluation missing": (_edit_state("run/eval_steps", lambda s: []), "eval"),
    "nan evaluation return": (_edit_state("run/eval_returns", lambda r: [[float("nan")]]), "eval_returns"),
    "a log row missing": (lambda s: [s["run"]["log"][k].pop() for k in s["run"]["log"]], "log steps"),
    "agent without its critic": (lambda s: s["agent"].pop("critic"), "critic"),
    "no buffer": (lambda s: s.pop("buffer"), "buffer"),
}


@pytest.mark.parametrize("bad", sorted(BAD_STATES))
def test_a_checkpoint_no_run_can_reach_is_refused_with_a_valid_checksum(mid_run, tmp_path, bad):
    config, ckpt, _ = mid_run
    edit, word = BAD_STATES[bad]
    state = load_checkpoint(ckpt)
    edit(state)
    target = tmp_path / "run.ckpt"
    save_checkpoint(state, target)  # re-saved: its checksum is valid
    before = target.read_bytes()
    where = re.escape(str(target))
    with pytest.raises(ValueError, match=rf"(?s)resume: the checkpoint at {where}.*no run of .*{word}"):
        train(config, run_path=tmp_path / "run.json", resume=True, progress=False)
    assert target.read_bytes() == before and not (tmp_path / "run.json").exists()


def test_a_checkpoint_that_is_not_a_training_state_is_refused(mid_run, tmp_path):
    config, _, _ = mid_run
    for state in ([1, 2, 3], {"config": "x"}, {"step": 3}):
        save_checkpoint(state, tmp_path / "run.ckpt")
        with pytest.raises(ValueError, match="resume: the checkpoint at"):
            train(config, run_path=tmp_path / "run.json", resume=True, progress=False)


def test_the_checked_checkpoint_still_resumes_exactly(mid_run, tmp_path):
    config, ckpt, reference = mid_run
    (tmp_path / "run.ckpt").write_bytes(ckpt.read_bytes())
    resumed = train(config, run_path=tmp_path / "run.json", resume=True, progress=False)
    np.testing.assert_array_equal(resumed.eval_returns, reference.eval_returns)
    np.testing.assert_array_equal(resumed.log["critic_loss"], reference.log["critic_loss"])


@pytest.mark.parametrize("fields", [dict(algo="ddpg"), dict(algo="ddpg_lap"), dict(algo="ddpg_pal"),
                                    dict(algo="ddpg_per", beta_schedule="linear:0:1"),
                                    dict(updates_during_warmup=True, warmup_steps=200, learning_starts=10),
                                    dict(batch_norm=True), dict(noise="ou", buffer_size=120),
                                    dict(env_id=HOPPER, per_skip_newest=True, algo="ddpg_per")],
                         ids=["ddpg", "lap", "pal", "per-linear-beta", "updates-during-warmup", "batch-norm",
                              "ou-noise-full-buffer", "hopper-per"])
def test_checkpoints_of_real_runs_pass_the_check(tmp_path, fields):
    config = tiny(**fields)
    state = load_checkpoint(_mid_run_checkpoint(tmp_path, config, at=130))
    obs_dim, act_dim = (15, 3) if config.env_id == HOPPER else (5, 1)
    check_training_state(state, config, obs_dim, act_dim)
    steps = [int(t.item()) for t in [v["step"] for v in state["agent"]["critic_opt"]["state"].values()]]
    assert set(steps) == {_updates_by(config, 130)} or (not steps and _updates_by(config, 130) == 0)


def _updates_by(config: TrainConfig, step: int) -> int:
    """The loop's cadence, written out for the test: one update per step from the first step t (0-based)
    after the warm-up (or from the start) at which the buffer holds learning_starts transitions."""
    if config.learning_starts > config.buffer_size:
        return 0
    first = max(0 if config.updates_during_warmup else config.warmup_steps, config.learning_starts - 1)
    return max(0, step - first)


@pytest.mark.parametrize("at", [100, 150])
def test_a_loop_with_another_cadence_resumes_its_own_checkpoints_exactly(tmp_path, monkeypatch, at):
    """Two updates per step (a toy cadence, as TD3-style loops vary it): the check reads the counts each part
    saved, so the checkpoint resumes, and the resumed run equals the one never stopped."""
    import ddpg_lib.run.training as training

    learn = training.TrainingLoop.learn
    monkeypatch.setattr(training.TrainingLoop, "learn", lambda self: (learn(self), learn(self)))
    config = tiny(algo="ddpg_per")
    reference = train(config, progress=False)
    ckpt = _mid_run_checkpoint(tmp_path, config, at=at)
    state = load_checkpoint(ckpt)
    check_training_state(state, config, 5, 1)
    steps = {int(v["step"].item()) for v in state["agent"]["critic_opt"]["state"].values()}
    assert steps == {2 * _updates_by(config, at)}  # twice the default cadence's count
    resumed = train(config, run_path=tmp_path / "run.json", checkpoint_path=ckpt, resume=True, progress=False)
    np.testing.assert_array_equal(resumed.eval_returns, reference.eval_returns)
    np.testing.assert_array_equal(resumed.log["critic_loss"], reference.log["critic_loss"])


# -- writes fail early and name their file --------------------------------------------------------------
def test_an_output_folder_that_cannot_be_written_fails_before_the_run(tmp_path):
    (tmp_path / "afile").write_text("x")
    steps = []
    for where in (tmp_path / "afile" / "run.json", Path("/proc/ddpg-lib-run.json")):
        with pytest.raises(OSError) as caught:
            train(tiny(), run_path=where, progress=False, callback=lambda step, *_: steps.append(step))
        assert caught.value.filename == str(where.parent) and "cannot write" in str(caught.value)
    assert steps == []  # not one step was trained


def test_cli_train_into_an_unwritable_folder_is_one_line_before_training(tmp_path, capsys):
    (tmp_path / "afile").write_text("x")
    args = ["train", "--total-steps", "240", "--eval-every", "120", "--eval-episodes", "1", "--warmup-steps", "80",
            "--buffer-size", "500", "--no-progress", "--out", "/proc/ddpg-lib-runs"]
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error:") and "/proc/ddpg-lib-runs" in err and "\n" not in err


def _disk_full(*args, **kwargs):
    raise OSError(errno.ENOSPC, "No space left on device")


@pytest.mark.parametrize("module,function,suffix", [("ddpg_lib.run.checkpoint", "atomic_write_bytes", ".ckpt"),
                                                    ("ddpg_lib.run.results", "atomic_write_text", ".json"),
                                                    ("ddpg_lib.run.policy", "atomic_torch_save", ".best_actor.pt")])
def test_a_full_disk_names_the_file_being_written(tmp_path, monkeypatch, capsys, module, function, suffix):
    monkeypatch.setattr(sys.modules[module], function, _disk_full)
    target = tmp_path / "run.json"
    with pytest.raises(OSError) as caught:
        train(tiny(checkpoint_every=60), run_path=target, progress=False)
    assert caught.value.errno == errno.ENOSPC and caught.value.filename.endswith(suffix)
    assert Path(caught.value.filename).parent == tmp_path and "No space left" in str(caught.value)


# -- show, and execution-only settings on resume ----------------------------------------------------------
def test_show_of_a_run_file_with_an_empty_config_is_one_line(good, capsys):
    data = json.loads(good.read_text())
    data["config"] = {}
    write_forged(good, data)
    assert main(["show", str(good)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error:") and good.name in err and "config lacks" in err and "\n" not in err


# Each execution field, a changed value for the resume and another for the finished run.
EXECUTION_CHANGES = [("checkpoint_every", 50, 51), ("checkpoint_every", 0, 7), ("torch_threads", 2, 3),
                     ("device", "auto", "cpu")]


def test_the_same_config_rule_ignores_the_execution_fields_alone():
    assert {field for field, _, _ in EXECUTION_CHANGES} == set(EXECUTION_FIELDS)  # every one is tested below
    base = TrainConfig()
    for field, value, _ in EXECUTION_CHANGES:
        assert computation_differences(base, dataclasses.replace(base, **{field: value})) == ""
    changed = dataclasses.replace(base, gamma=0.9, checkpoint_every=5)
    assert computation_differences(base, changed) == "gamma: 0.99 -> 0.9"
    with pytest.raises(TypeError, match="new must be a TrainConfig"):
        computation_differences(base, base.to_dict())


@pytest.mark.parametrize("field,value,other", EXECUTION_CHANGES)
def test_execution_fields_do_not_block_resume(mid_run, tmp_path, field, value, other):
    if field == "device" and torch.cuda.is_available():
        pytest.skip("device='auto' trains on CUDA here: the same run to float rounding, not bit for bit")
    config, ckpt, reference = mid_run
    (tmp_path / "run.ckpt").write_bytes(ckpt.read_bytes())
    changed = dataclasses.replace(config, **{field: value})
    resumed = train(changed, run_path=tmp_path / "run.json", resume=True, progress=False)
    np.testing.assert_array_equal(resumed.eval_returns, reference.eval_returns)
    if field == "torch_threads":  # more threads sum the update's products in another order: equal to rounding
        np.testing.assert_allclose(resumed.log["critic_loss"], reference.log["critic_loss"], rtol=1e-5)
    else:  # the identical run
        np.testing.assert_array_equal(resumed.log["critic_loss"], reference.log["critic_loss"])
    assert RunResult.load(tmp_path / "run.json").config[field] == value  # the run file says how it ended
    again = train(dataclasses.replace(config, **{field: other}), run_path=tmp_path / "run.json", resume=True,
                  progress=False)  # a finished run: returned, whatever its execution settings were
    assert again.best == resumed.best and again.created == resumed.created


@pytest.mark.parametrize("field,value,other", EXECUTION_CHANGES)
def test_is_done_ignores_the_fields_resume_ignores(tmp_path, field, value, other):
    config = TrainConfig(total_steps=6000)
    fake_run(config).save(run_file_path(config, tmp_path))
    assert is_done(dataclasses.replace(config, **{field: value}), tmp_path)
    fake_run(dataclasses.replace(config, gamma=0.9)).save(run_file_path(config, tmp_path))  # computed another run
    assert not is_done(dataclasses.replace(config, **{field: value}), tmp_path)


def test_settings_that_change_the_computation_still_block_resume(mid_run, tmp_path):
    config, ckpt, _ = mid_run
    (tmp_path / "run.ckpt").write_bytes(ckpt.read_bytes())
    with pytest.raises(ValueError, match="gamma: 0.99 -> 0.9"):
        train(dataclasses.replace(config, gamma=0.9, checkpoint_every=50), run_path=tmp_path / "run.json",
              resume=True, progress=False)



def test_temporaries_of_a_writer_killed_mid_write_are_removed_at_the_next_start(tmp_path):
    """kill -9 during a checkpoint write leaves ``.run.ckpt.PID.*.tmp`` behind; the next train of the run
    removes those of dead writers (and of the older naming, without a pid) and keeps a live writer's."""
    import subprocess
    import sys

    from ddpg_lib.run.files import remove_orphaned_temporaries

    run = tmp_path / "run.json"
    dead = int(subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True,
                              text=True).stdout)
    orphans = [tmp_path / f".run.ckpt.{dead}.k2j4x9.tmp", tmp_path / ".run.ckpt.a8b1c2d3.tmp",
               tmp_path / f".run.json.{dead}.q1w2e3.tmp", tmp_path / f".run.best_actor.pt.{dead}.z9y8.tmp"]
    live = tmp_path / f".run.ckpt.{os.getpid()}.r5t6y7.tmp"
    other = tmp_path / f".other.ckpt.{dead}.u8i9o0.tmp"
    for f in (*orphans, live, other):
        f.write_bytes(b"half a checkpoint")
    train(tiny(), run_path=run, progress=False)
    assert not any(f.exists() for f in orphans)
    assert live.exists() and other.exists()  # a writer still running, and another run's file, are left alone
    assert remove_orphaned_temporaries(run.with_suffix(".ckpt")) == []
    assert sorted(p.name for p in tmp_path.iterdir() if p.name.endswith(".tmp")) == sorted([live.name, other.name])
