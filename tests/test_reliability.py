"""Nothing lost, nothing silently wrong: bad values, damaged files, non-finite numerics, overwrites,
signals and kills — each answered by a clear error (one line on the CLI) that leaves state intact."""

from __future__ import annotations

import copy
import dataclasses
import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import torch
from holding import holding_env, wait_until_held

from ddpg_lib import DDPG, Batch, PrioritizedReplayBuffer, ReplayBuffer, RunResult, TrainConfig, train
from ddpg_lib.__main__ import main
from ddpg_lib.experiments import load_runs, report
from ddpg_lib.run.checkpoint import load_checkpoint

BAD_CONFIG_VALUES = [
    ("seed", -1), ("seed", 2**70), ("seed", 1.5), ("seed", True), ("total_steps", 0), ("total_steps", 10**12),
    ("eval_every", 0), ("eval_episodes", 0), ("batch_size", 0), ("batch_size", 10**7), ("buffer_size", 0),
    ("buffer_size", 10**12), ("learning_starts", -1), ("warmup_steps", -5), ("checkpoint_every", -1),
    ("torch_threads", 0), ("log_every", 0), ("gamma", -0.1), ("gamma", 1.5), ("gamma", float("nan")),
    ("tau", 0.0), ("tau", 2.0), ("actor_lr", 0.0), ("actor_lr", -1e-3), ("actor_lr", float("inf")),
    ("actor_lr", 1e30), ("critic_lr", float("inf")), ("critic_lr", 1e30), ("critic_lr", float("nan")),
    ("critic_weight_decay", float("inf")), ("critic_weight_decay", -1.0), ("noise_std", -0.1),
    ("noise_std", float("inf")), ("ou_theta", float("nan")), ("ou_sigma", -1.0), ("alpha", float("inf")),
    ("alpha", -0.5), ("eps", float("inf")), ("eps", 0.0), ("eps", -1e-6), ("beta_schedule", "linear:0"),
    ("beta_schedule", "constant:2"), ("env_id", "Nope-v0"), ("algo", "td3"), ("noise", "pink"),
    ("device", "tpu"), ("batch_norm", "yes"), ("final_init", "xavier"), ("gamma", "0.99"), ("actor_lr", None),
    ("eval_episodes", 2.0), ("buffer_size", "1000"), ("tau", float("inf")), ("gamma", float("inf")),
    ("noise_std", float("nan")), ("alpha", float("nan")), ("critic_weight_decay", 2.0), ("ou_theta", -0.1),
    ("learning_starts", 10**12), ("warmup_steps", 1.5), ("critic_decay_biases", 1), ("eval_repeat_starts", "no"),
    ("updates_during_warmup", None), ("per_skip_newest", 0), ("torch_threads", 10**6), ("log_every", -1),
]


@pytest.mark.parametrize("field,value", BAD_CONFIG_VALUES)
def test_bad_config_values_are_refused_naming_the_field(field, value):
    with pytest.raises((ValueError, TypeError), match=field):
        TrainConfig(**{field: value})


@pytest.mark.parametrize("field,value", [("batch_size", -5), ("actor_lr", float("inf")), ("seed", 3)])
def test_config_cannot_be_changed_after_construction(field, value):
    config = TrainConfig()
    with pytest.raises(dataclasses.FrozenInstanceError):
        setattr(config, field, value)
    assert config == TrainConfig()
    if field == "seed":
        assert dataclasses.replace(config, seed=3).seed == 3  # the way to a changed copy


BAD_TRANSITIONS = [
    ("obs", dict(obs=[np.nan, 0.0])), ("obs", dict(obs=[np.inf, 0.0])), ("action", dict(action=[np.inf])),
    ("action", dict(action=[np.nan])), ("next_obs", dict(next_obs=[0.0, -np.inf])), ("reward", dict(reward=np.nan)),
    ("reward", dict(reward=np.inf)), ("terminated", dict(terminated="False")), ("terminated", dict(terminated=2)),
    ("terminated", dict(terminated=None)), ("obs", dict(obs=[1.0, 2.0, 3.0])),
]


@pytest.mark.parametrize("make", [lambda: ReplayBuffer(8, 2, 1, seed=0),
                                  lambda: PrioritizedReplayBuffer(8, 2, 1, seed=0)], ids=["uniform", "per"])
@pytest.mark.parametrize("name,bad", BAD_TRANSITIONS)
def test_buffers_refuse_non_finite_or_malformed_transitions(make, name, bad):
    buf = make()
    good = dict(obs=[0.0, 1.0], action=[0.5], reward=1.0, next_obs=[1.0, 1.0], terminated=False)
    buf.add(**good)
    before = copy.deepcopy(buf.state_dict())
    with pytest.raises((ValueError, TypeError), match=name):
        buf.add(**{**good, **bad})
    after = buf.state_dict()
    assert len(buf) == 1 and all(np.array_equal(np.asarray(before[k]), np.asarray(after[k]))
                                 for k in before if k != "rng")


def _batch(n=16, obs_dim=3, act_dim=1, **bad) -> Batch:
    rng = np.random.default_rng(0)
    fields = dict(obs=rng.standard_normal((n, obs_dim)).astype(np.float32),
                  action=rng.uniform(-1, 1, (n, act_dim)).astype(np.float32),
                  reward=rng.standard_normal(n).astype(np.float32),
                  next_obs=rng.standard_normal((n, obs_dim)).astype(np.float32),
                  terminated=np.zeros(n, np.float32), weights=np.ones(n, np.float32), indices=np.arange(n))
    for name, value in bad.items():
        fields[name] = fields[name].copy()
        fields[name].flat[0] = value
    return Batch(**fields)


def _params(agent: DDPG) -> list[torch.Tensor]:
    return [p.detach().clone() for net in (agent.actor, agent.critic, agent.actor_target, agent.critic_target)
            for p in net.parameters()]


@pytest.mark.parametrize("name,value", [("reward", np.nan), ("reward", np.inf), ("weights", np.nan),
                                        ("obs", np.inf), ("obs", np.nan), ("next_obs", np.inf),
                                        ("action", np.nan), ("terminated", np.nan)])
def test_update_refuses_a_non_finite_batch_and_leaves_the_agent_as_it_was(name, value):
    agent = DDPG(3, 1, [-1.0], [1.0])
    before = _params(agent)
    with pytest.raises(ValueError, match=f"batch.{name}"):
        agent.update(_batch(**{name: value}))
    assert all(torch.equal(a, b) for a, b in zip(before, _params(agent)))
    agent.update(_batch())  # and it still learns from a good batch
    assert not all(torch.equal(a, b) for a, b in zip(before, _params(agent)))


def test_a_loss_that_overflows_stops_before_any_step():
    agent = DDPG(3, 1, [-1.0], [1.0])
    before = _params(agent)
    with pytest.raises(FloatingPointError, match="not finite"):
        agent.update(_batch(reward=3e38))  # finite, but its square overflows float32
    assert all(torch.equal(a, b) for a, b in zip(before, _params(agent)))


def test_priorities_that_would_overflow_the_total_are_refused():
    buf = PrioritizedReplayBuffer(8, 1, 1, alpha=1.0, seed=0)
    for k in range(4):
        buf.add([k], [0.0], 0.0, [k], False)
    buf.update_priorities([0], [1.5e308])
    before = buf.priorities().copy()
    with pytest.raises(ValueError, match="overflows"):
        buf.update_priorities([1], [1.5e308])
    np.testing.assert_array_equal(buf.priorities(), before)
    assert np.isfinite(buf.tree.total)
    assert len(set(buf.sample(4).indices.tolist())) >= 1


# -- files -----------------------------------------------------------------------------------------
def tiny(**kw) -> TrainConfig:
    base = dict(total_steps=240, eval_every=120, eval_episodes=1, warmup_steps=80, log_every=60,
                buffer_size=500, checkpoint_every=100)
    return TrainConfig(**{**base, **kw})


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    """A finished run file and a mid-run checkpoint of the same config."""
    folder = tmp_path_factory.mktemp("finished")
    config = tiny()
    ckpt_copy = folder / "mid.ckpt"

    def keep(step, *_):
        if step == 101:
            ckpt_copy.write_bytes((folder / "run.ckpt").read_bytes())

    train(config, run_path=folder / "run.json", progress=False, callback=keep)
    return config, folder / "run.json", ckpt_copy


DAMAGES = {
    "empty": lambda b: b"",
    "truncated": lambda b: b[: len(b) // 2],
    "binary": lambda b: bytes(range(256)) * 4,
    "flipped": lambda b: b[:-200] + bytes(x ^ 0xFF for x in b[-200:-192]) + b[-192:],
}


@pytest.mark.parametrize("damage", sorted(DAMAGES))
def test_damaged_checkpoints_are_refused_never_resumed(finished, tmp_path, damage):
    config, _, ckpt = finished
    bad = tmp_path / "run.ckpt"
    bad.write_bytes(DAMAGES[damage](ckpt.read_bytes()))
    with pytest.raises(ValueError, match="checkpoint"):
        load_checkpoint(bad)
    with pytest.raises(ValueError, match=str(bad)):
        train(config, run_path=tmp_path / "run.json", resume=True, progress=False)
    assert not (tmp_path / "run.json").exists()


def test_a_checkpoint_without_the_header_is_refused_naming_the_fix(finished, tmp_path):
    """A bare ``torch.save`` file, as checkpoints were before they had a checksum: refused, not loaded unchecked."""
    import io

    config, _, ckpt = finished
    payload = ckpt.read_bytes().partition(b"\n")[2]  # a whole training state, without the header line
    assert payload[:2] == b"PK" and "agent" in torch.load(io.BytesIO(payload), weights_only=False)
    old = tmp_path / "run.ckpt"
    old.write_bytes(payload)
    with pytest.raises(ValueError, match="without the .* header .* no longer reads: delete it, or train with --overwr"):
        load_checkpoint(old)
    with pytest.raises(ValueError, match=str(old)):
        train(config, run_path=tmp_path / "run.json", resume=True, progress=False)
    assert old.read_bytes() == payload and not (tmp_path / "run.json").exists()  # left as it was


@pytest.mark.parametrize("damage", sorted(DAMAGES))
def test_damaged_run_files_are_named(finished, tmp_path, damage):
    _, run_file, _ = finished
    bad = tmp_path / "bad.json"
    bad.write_bytes(DAMAGES[damage](run_file.read_bytes()))
    with pytest.raises(ValueError, match="not a readable run file"):
        RunResult.load(bad)


def test_an_edited_number_fails_the_run_file_checksum(finished, tmp_path):
    _, run_file, _ = finished
    data = json.loads(run_file.read_text())
    data["eval_returns"][0][0] += 1.0
    (tmp_path / "edited.json").write_text(json.dumps(data))
    with pytest.raises(ValueError, match="checksum mismatch"):
        RunResult.load(tmp_path / "edited.json")


@pytest.mark.parametrize("payload", ['{"config": {}}', "[1, 2]", '{"format_version": 99}', "not json"])
def test_wrong_schema_run_files_are_refused(tmp_path, payload):
    (tmp_path / "x.json").write_text(payload)
    with pytest.raises(ValueError, match="x.json"):
        RunResult.load(tmp_path / "x.json")


def test_report_skips_and_names_a_corrupt_file_among_good_ones(finished, tmp_path, capsys):
    _, run_file, _ = finished
    (tmp_path / "runs").mkdir()
    for seed in range(3):
        (tmp_path / "runs" / f"good{seed}.json").write_bytes(run_file.read_bytes())
    (tmp_path / "runs" / "broken.json").write_text("{")
    assert len(load_runs(tmp_path)) == 3
    assert "broken.json" in capsys.readouterr().err
    with pytest.raises(ValueError, match=f"holds run files itself.*pass the results folder above it \\({tmp_path}\\)"):
        load_runs(tmp_path / "runs")  # one layout: the folder of run files is not a results folder


def test_run_files_outside_the_runs_folder_are_refused_naming_the_fix(finished, tmp_path):
    _, run_file, _ = finished
    (tmp_path / "loose.json").write_bytes(run_file.read_bytes())
    with pytest.raises(ValueError, match=f"holds run files itself.*move them into {tmp_path / 'runs'}"):
        load_runs(tmp_path)
    (tmp_path / "runs").mkdir()
    (tmp_path / "loose.json").rename(tmp_path / "runs" / "loose.json")
    assert len(load_runs(tmp_path)) == 1
    assert load_runs(tmp_path / "nothing") == []  # no run files at all: nothing to load, no error


def test_a_finished_run_is_not_overwritten_without_consent(finished, tmp_path):
    config, run_file, _ = finished
    target = tmp_path / "run.json"
    target.write_bytes(run_file.read_bytes())
    with pytest.raises(FileExistsError, match="overwrite"):
        train(config, run_path=target, progress=False)
    same = train(config, run_path=target, resume=True, progress=False)  # resume: returned as it is
    assert same.best == RunResult.load(run_file).best and target.read_bytes() == run_file.read_bytes()
    with pytest.raises(ValueError, match="seed: 0 -> 1"):
        train(dataclasses.replace(config, seed=1), run_path=target, resume=True, progress=False)
    fresh = train(config, run_path=target, progress=False, overwrite=True)
    np.testing.assert_array_equal(fresh.eval_returns, RunResult.load(run_file).eval_returns)


def test_a_checkpoint_is_not_overwritten_without_consent(finished, tmp_path):
    config, _, ckpt = finished
    (tmp_path / "run.ckpt").write_bytes(ckpt.read_bytes())
    with pytest.raises(FileExistsError, match="--resume"):
        train(config, run_path=tmp_path / "run.json", progress=False)
    with pytest.raises(ValueError, match="total_steps: 240 -> 300"):
        train(dataclasses.replace(config, total_steps=300), run_path=tmp_path / "run.json", resume=True,
              progress=False)
    assert (tmp_path / "run.ckpt").read_bytes() == ckpt.read_bytes()


def test_files_get_the_usual_permissions(finished):
    _, run_file, _ = finished
    mask = os.umask(0)
    os.umask(mask)
    assert run_file.stat().st_mode & 0o777 == 0o666 & ~mask


# -- the command line --------------------------------------------------------------------------------
def _one_line_error(capsys, args, *words):
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error:") and "\n" not in err and "Traceback" not in err, err
    for word in words:
        assert word in err, err


@pytest.mark.parametrize("args,words", [
    (["train", "--alpha", "inf"], ["alpha"]), (["train", "--eps", "inf"], ["eps"]),
    (["train", "--actor-lr", "-1e-3"], ["actor_lr"]), (["train", "--actor-lr", "inf"], ["actor_lr"]),
    (["train", "--critic-lr", "1e30"], ["critic_lr"]), (["train", "--critic-weight-decay", "inf"], ["critic_weight"]),
    (["train", "--seed", "99999999999999999999"], ["seed"]),
    (["train", "--buffer-size", "1000000000000"], ["buffer_size"]),
    (["train", "--batch-size", "100000000"], ["batch_size"]), (["train", "--gamma", "-0.5"], ["gamma"]),
    (["train", "--tau", "-1"], ["tau"]), (["train", "--device", "tpu"], ["device"]),
    (["train", "--noise", "pink"], ["noise"]), (["train", "--beta-schedule", "linear:2:3"], ["beta"]),
    (["report", "no/such/folder"], ["no such folder"]),
])
def test_cli_bad_values_are_one_line_errors(capsys, monkeypatch, tmp_path, args, words):
    monkeypatch.chdir(tmp_path)
    _one_line_error(capsys, args, *words)


@pytest.mark.parametrize("damage", sorted(DAMAGES))
def test_cli_show_of_a_damaged_file_names_it(finished, tmp_path, capsys, damage):
    _, run_file, _ = finished
    bad = tmp_path / "bad.json"
    bad.write_bytes(DAMAGES[damage](run_file.read_bytes()))
    _one_line_error(capsys, ["show", str(bad)], "bad.json")


def test_cli_file_problems_are_one_line_errors(finished, tmp_path, capsys):
    _, run_file, _ = finished
    _one_line_error(capsys, ["show", str(run_file), "--png", str(tmp_path / "missing" / "x.png")], "--png")
    (tmp_path / "empty").mkdir()
    _one_line_error(capsys, ["report", str(tmp_path / "empty")], "no complete run files")
    (tmp_path / "afile").write_text("x")
    _one_line_error(capsys, ["train", "--out", str(tmp_path / "afile")], "--out", "not a folder")


QUICK = ["--total-steps", "240", "--eval-every", "120", "--eval-episodes", "1", "--warmup-steps", "80",
         "--buffer-size", "500", "--no-progress"]


def test_cli_overwrite_and_resume_of_a_finished_run(tmp_path, capsys):
    out = ["--out", str(tmp_path)]
    assert main(["train", *QUICK, *out]) == 0
    _one_line_error(capsys, ["train", *QUICK, *out], "overwrite")
    assert main(["train", *QUICK, *out, "--resume"]) == 0
    assert "nothing to do" in capsys.readouterr().out
    assert main(["train", *QUICK, *out, "--overwrite"]) == 0
    assert len(list(tmp_path.glob("runs/*.json"))) == 1


def test_cli_resume_from_garbage_checkpoint_is_one_line(tmp_path, capsys):
    from ddpg_lib.__main__ import _config_from_args, build_parser
    from ddpg_lib.experiments import run_id
    from ddpg_lib.run.run_files import RunFiles

    config = _config_from_args(build_parser().parse_args(["train", *QUICK]))  # as the CLI builds it (quick mode too)
    ckpt = RunFiles.in_results(tmp_path, run_id(config)).checkpoint
    ckpt.parent.mkdir()
    ckpt.write_bytes(b"{not a header\n" + b"\x00" * 64)
    _one_line_error(capsys, ["train", *QUICK, "--out", str(tmp_path), "--resume"], "checkpoint", ".ckpt")


# -- signals and kills ---------------------------------------------------------------------------------
SCRIPT = """
import sys
from ddpg_lib import TrainConfig, train
config = TrainConfig(env_id="HopperBulletEnv-v0", algo="ddpg_per", total_steps=600, eval_every=200, eval_episodes=1,
                     warmup_steps=100, log_every=100, buffer_size=1000, checkpoint_every=50)
try:
    train(config, run_path=sys.argv[1], resume=True, progress=False)
except KeyboardInterrupt:
    sys.exit(130)
"""


def _reference(tmp_path_factory) -> RunResult:
    folder = tmp_path_factory.mktemp("reference")
    subprocess.run([sys.executable, "-c", SCRIPT, str(folder / "run.json")], check=True)
    return RunResult.load(folder / "run.json")


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    return _reference(tmp_path_factory)


def _start(path):
    return subprocess.Popen([sys.executable, "-c", SCRIPT, str(path)], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)


def _wait_for_checkpoint(path, proc, timeout=60.0):
    ckpt = path.with_suffix(".ckpt")
    deadline = time.monotonic() + timeout
    while not ckpt.exists() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    return ckpt


@pytest.mark.slow
def test_sigterm_writes_a_checkpoint_and_the_run_resumes_exactly(tmp_path, reference):
    path, held = tmp_path / "run.json", tmp_path / "held"
    proc = subprocess.Popen([sys.executable, "-c", SCRIPT, str(path)], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, env=holding_env(dict(os.environ), held, 300))
    wait_until_held(held, 1, proc)  # past its checkpoint at step 300, waiting for the signal
    proc.send_signal(signal.SIGTERM)
    code = proc.wait(timeout=120)
    assert code == 130 and path.with_suffix(".ckpt").exists() and not path.exists()
    subprocess.run([sys.executable, "-c", SCRIPT, str(path)], check=True)
    np.testing.assert_array_equal(RunResult.load(path).eval_returns, reference.eval_returns)


@pytest.mark.slow
@pytest.mark.parametrize("delay", [0.3, 0.9, 1.7])
def test_kill_9_at_any_moment_loses_nothing_finished(tmp_path, reference, delay):
    """SIGKILL gives no chance to clean up: whatever checkpoint is on disk must be whole, and resuming
    from it must give the uninterrupted run."""
    path = tmp_path / "run.json"
    proc = _start(path)
    _wait_for_checkpoint(path, proc)
    time.sleep(delay)
    proc.kill()
    code = proc.wait(timeout=30)
    if code == 0:
        pytest.skip("the run finished before the kill arrived")
    assert code == -signal.SIGKILL, f"the run had stopped before the kill (exit code {code})"
    if not path.exists():  # killed mid-run, past a checkpoint (else after its run file, while it exited)
        assert path.with_suffix(".ckpt").exists()
    subprocess.run([sys.executable, "-c", SCRIPT, str(path)], check=True)
    np.testing.assert_array_equal(RunResult.load(path).eval_returns, reference.eval_returns)


def test_report_of_the_train_output_folder(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("DDPG_LIB_QUICK", "1")  # short runs count as cells, as in quick mode
    budget_only = ["--total-steps", "240", "--eval-every", "120", "--eval-episodes", "1", "--warmup-steps", "10000"]
    assert main(["train", *budget_only, "--no-progress", "--out", str(tmp_path)]) == 0
    assert len(list(tmp_path.glob("runs/*.json"))) == 1  # the layout reproduce writes and report reads
    written = report(tmp_path)
    assert written and all(p.is_dir() for p in written)


@pytest.mark.skipif(torch.cuda.is_available(), reason="needs a machine without CUDA")
def test_cli_cuda_without_cuda_is_one_line(tmp_path, capsys):
    _one_line_error(capsys, ["train", *QUICK, "--device", "cuda", "--out", str(tmp_path)], "cuda", "not available")


# -- one run, one process --------------------------------------------------------------------------------
def test_run_lock_is_exclusive_and_stale_locks_are_taken_over(tmp_path):
    from ddpg_lib.experiments.locks import run_lock
    from ddpg_lib.run.run_files import RunFiles

    run = tmp_path / "run.json"
    with run_lock(run) as first:
        with run_lock(run) as second:
            assert first and not second
        assert RunFiles(run).lock.exists()
    assert not RunFiles(run).lock.exists()
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True,
                          text=True).stdout.strip()
    import socket

    RunFiles(run).lock.write_text(json.dumps({"host": socket.gethostname(), "pid": int(dead)}))
    with run_lock(run) as taken:
        assert taken  # its owner is gone
    RunFiles(run).lock.write_text("garbage")
    with run_lock(run) as taken:
        assert taken


@pytest.mark.slow
def test_concurrent_reproduce_invocations_split_the_grid(tmp_path):
    code = ("import sys; from ddpg_lib.__main__ import main; "
            "sys.exit(main(['reproduce', 'figure1', '--total-steps', '300', '--jobs', '1', '--out', sys.argv[1]]))")
    env = {**os.environ, "DDPG_LIB_QUICK": "1"}
    procs = [subprocess.Popen([sys.executable, "-c", code, str(tmp_path)], env=env, stdout=subprocess.PIPE,
                              stderr=subprocess.DEVNULL, text=True) for _ in range(2)]
    outs = [p.communicate(timeout=300)[0] for p in procs]
    assert all(p.returncode == 0 for p in procs)
    import re

    ran = [int(re.search(r"(\d+) runs in", out).group(1)) if "runs in" in out else 0 for out in outs]
    assert sum(ran) == 4, outs  # the four runs of the grid, each run once
    assert len(list((tmp_path / "runs").glob("*.json"))) == 4 and not list((tmp_path / "runs").glob("*.lock"))


def test_training_that_diverges_stops_with_a_clear_error_and_keeps_the_last_good_checkpoint(tmp_path):
    config = tiny(checkpoint_every=100)
    path = tmp_path / "run.json"
    saved = {}

    def poison(step, agent, buffer):
        if step == 101:  # the checkpoint of step 100 is written after that step's callback
            saved["ckpt"] = path.with_suffix(".ckpt").read_bytes()
        if step == 150:
            with torch.no_grad():
                agent.critic.out.weight.fill_(float("nan"))  # as a blown-up update would leave it

    with pytest.raises(FloatingPointError, match="not finite"):
        train(config, run_path=path, progress=False, callback=poison)
    assert not path.exists()
    assert path.with_suffix(".ckpt").read_bytes() == saved["ckpt"]  # the step-100 checkpoint, untouched
    assert load_checkpoint(path.with_suffix(".ckpt"))["step"] == 100


def test_a_write_that_fails_names_the_file_and_keeps_the_old_one(tmp_path, monkeypatch, capsys):
    import ddpg_lib.run.results as results

    good = tmp_path / "run.json"
    RunResult(config=TrainConfig().to_dict()).save(good)
    before = good.read_bytes()

    def refuse(src, dst):
        raise PermissionError(13, "Permission denied", str(dst))

    monkeypatch.setattr(results.os, "replace", refuse)
    with pytest.raises(PermissionError):
        RunResult(config=TrainConfig(seed=1).to_dict()).save(good)
    assert good.read_bytes() == before and not list(tmp_path.glob(".*.tmp"))
