"""Nothing lost between processes, round two: a lock says who holds it and since when, a lock no live process
holds is taken, and a grid that skips a run for a lock says so and exits non-zero; ``reproduce`` forwards SIGTERM
and Ctrl-C to its runs, waits for their checkpoints and exits 143 / 130 naming what to resume; ``train`` takes the
per-run lock too."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from holding import holding_env, wait_until_held

from ddpg_lib import RunResult, TrainConfig
from ddpg_lib.__main__ import main
from ddpg_lib.experiments import experiment_configs, run_configs, run_file_path
from ddpg_lib.experiments.locks import lock_is_held, lock_owner, run_lock
from ddpg_lib.experiments.running import RunsNotFinished
from ddpg_lib.run.run_files import RunFiles


def tiny_configs(count: int = 2, **kw) -> list[TrainConfig]:
    budget = dict(total_steps=150, eval_every=75, eval_episodes=1, warmup_steps=50, buffer_size=300, log_every=75)
    return experiment_configs("figure1", seeds=[0], **{**budget, **kw})[:count]


def _forge_lock(path: Path, **record) -> None:
    """A lock file that no process holds, recording ``record``."""
    RunFiles(path).lock.parent.mkdir(parents=True, exist_ok=True)
    RunFiles(path).lock.write_text(json.dumps({"host": socket.gethostname(), "started": time.time(), **record}))


def _dead_pid() -> int:
    return int(subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True,
                              text=True).stdout)


HOLDER = ("import sys, time\nfrom ddpg_lib.experiments.locks import run_lock\n"
          "with run_lock(sys.argv[1]) as mine:\n    print(mine, flush=True)\n    time.sleep(float(sys.argv[2]))\n")


def _hold_lock(run: Path, seconds: float) -> subprocess.Popen:
    """Another process holding the lock of ``run`` for ``seconds`` (it has taken it when this returns)."""
    run.parent.mkdir(parents=True, exist_ok=True)
    proc = subprocess.Popen([sys.executable, "-c", HOLDER, str(run), str(seconds)], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "True"
    return proc


def _backdate_lock(run: Path, days: float) -> None:
    """Rewrite the held lock's record as taken ``days`` ago (the holder keeps the lock: same file)."""
    record = json.loads(RunFiles(run).lock.read_text())
    RunFiles(run).lock.write_text(json.dumps({**record, "started": time.time() - days * 86400}))


# -- what a lock records, and who may take it ----------------------------------------------------------------
def test_a_lock_records_host_pid_and_start_time(tmp_path):
    run = tmp_path / "run.json"
    before = time.time()
    with run_lock(run) as mine:
        record = json.loads(RunFiles(run).lock.read_text())
        owner, held = lock_owner(run), lock_is_held(run)
    assert mine and held and record["host"] == socket.gethostname() and record["pid"] == os.getpid()
    assert before - 1 <= record["started"] <= time.time() + 1
    assert owner is not None and owner.pid == os.getpid()
    assert str(os.getpid()) in owner.describe() and "since" in owner.describe()
    assert not lock_is_held(run) and not RunFiles(run).lock.exists()


@pytest.mark.parametrize("record", [dict(pid=1), dict(pid=os.getppid()), dict(pid=_dead_pid(), started=0.0),
                                    dict(pid=-4), dict(pid=2**80), dict(pid="x"), dict(host="elsewhere", pid=7)],
                         ids=["live-pid-1", "parent-pid", "dead", "negative", "huge", "text", "another-host"])
def test_a_lock_file_no_process_holds_is_taken_whatever_it_records(tmp_path, record):
    run = tmp_path / "run.json"
    _forge_lock(run, **record)
    assert not lock_is_held(run)
    with run_lock(run) as mine:
        assert mine and lock_owner(run).pid == os.getpid()


def test_a_lock_another_process_holds_is_left_alone_until_that_process_dies(tmp_path):
    run = tmp_path / "run.json"
    holder = _hold_lock(run, 60)
    try:
        with run_lock(run) as mine:
            assert not mine and lock_is_held(run) and lock_owner(run).pid == holder.pid
        assert RunFiles(run).lock.exists()  # left as it was
    finally:
        holder.kill()  # SIGKILL: no chance to clean up, the lock file stays
        holder.wait()
    assert RunFiles(run).lock.exists() and not lock_is_held(run)
    with run_lock(run) as mine:
        assert mine  # the system released the dead holder's lock


# -- a grid that skips a locked run says so -----------------------------------------------------------------
@pytest.mark.parametrize("hold_seconds, backdate, words", [
    (60, 3, ["held longer than", "stop that process"]),  # held by a live process for longer than a run takes
    (1.5, 0, ["released the lock before the run finished"]),  # let go without training it
], ids=["held-too-long", "released-unfinished"])
def test_a_run_skipped_for_a_lock_is_named_and_the_grid_fails(tmp_path, hold_seconds, backdate, words):
    configs = tiny_configs()
    locked = run_file_path(configs[1], tmp_path)
    holder = _hold_lock(locked, hold_seconds)
    try:
        if backdate:
            _backdate_lock(locked, backdate)
        with pytest.raises(RunsNotFinished, match="1 skipped, locked by another process") as caught:
            run_configs(configs, tmp_path, jobs=1, progress=False)
    finally:
        holder.kill()
        holder.wait()
    message = str(caught.value)
    assert locked.stem in message and all(word in message for word in words), message
    if backdate:
        assert f"pid {holder.pid}" in message and str(RunFiles(locked).lock) in message
    assert run_file_path(configs[0], tmp_path).exists() and not locked.exists()  # the other run was trained


def test_cli_reproduce_that_skips_a_locked_run_exits_2_naming_it(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("DDPG_LIB_QUICK", "1")
    from ddpg_lib.experiments.quick import QUICK_BUDGET

    args = ["reproduce", "alpha0", "--total-steps", "150", "--jobs", "1", "--out", str(tmp_path), "--no-progress"]
    config = experiment_configs("alpha0", seeds=[0], **{**QUICK_BUDGET, "total_steps": 150})[0]  # as reproduce does
    holder = _hold_lock(run_file_path(config, tmp_path), 60)
    try:
        _backdate_lock(run_file_path(config, tmp_path), 3)
        assert main(args) == 2
    finally:
        holder.kill()
        holder.wait()
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert err.startswith("error:") and run_file_path(config, tmp_path).stem in err and f"pid {holder.pid}" in err


@pytest.mark.slow
def test_a_run_another_process_is_training_is_waited_for(tmp_path):
    """A second grid on the same folder waits for the run the first holds, then counts it as done."""
    config = tiny_configs(1)[0]
    holder = ("import sys, time\nfrom ddpg_lib import TrainConfig, train\n"
              "from ddpg_lib.experiments.locks import run_lock\n"
              f"config = TrainConfig.from_dict({config.to_dict()!r})\n"
              "with run_lock(sys.argv[1]) as mine:\n    time.sleep(3)\n"
              "    train(config, run_path=sys.argv[1], progress=False)\n")
    path = run_file_path(config, tmp_path)
    path.parent.mkdir(parents=True)
    proc = subprocess.Popen([sys.executable, "-c", holder, str(path)])
    try:
        deadline = time.monotonic() + 60
        while not RunFiles(path).lock.exists() and time.monotonic() < deadline:
            time.sleep(0.05)
        run_configs([config], tmp_path, jobs=1, progress=False)  # returns once the other has finished it
        assert path.exists() and RunResult.load(path).status == "complete"
    finally:
        proc.wait(timeout=120)
    assert proc.returncode == 0


# -- train takes the per-run lock --------------------------------------------------------------------------
QUICK = ["--total-steps", "240", "--eval-every", "120", "--eval-episodes", "1", "--warmup-steps", "80",
         "--buffer-size", "500", "--no-progress"]


def _cli_run_path(out: Path) -> Path:
    from ddpg_lib.__main__ import _config_from_args, build_parser
    from ddpg_lib.experiments import run_id

    config = _config_from_args(build_parser().parse_args(["train", *QUICK]))
    return RunFiles.in_results(out, run_id(config)).run_file  # where train --out writes


def test_cli_train_of_a_run_another_process_holds_is_one_line_and_trains_nothing(tmp_path, capsys):
    path = _cli_run_path(tmp_path)
    with run_lock(path) as mine:  # held as a concurrent train or reproduce would hold it
        assert mine
        assert main(["train", *QUICK, "--out", str(tmp_path)]) == 2
        assert main(["train", *QUICK, "--out", str(tmp_path), "--overwrite"]) == 2  # not even with --overwrite
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and all(line.startswith("error:") for line in err)
    assert "being trained by another process" in err[0] and f"pid {os.getpid()}" in err[0]
    assert not path.exists() and not RunFiles(path).lock.exists()


def test_cli_train_releases_its_lock_when_done_and_when_interrupted(tmp_path, monkeypatch):
    path = _cli_run_path(tmp_path)
    assert main(["train", *QUICK, "--out", str(tmp_path)]) == 0
    assert path.exists() and not RunFiles(path).lock.exists()

    import ddpg_lib.run.training as training

    real = training.TrainingLoop.advance

    def interrupted(self):
        if self.step == 100:
            raise KeyboardInterrupt
        return real(self)

    monkeypatch.setattr(training.TrainingLoop, "advance", interrupted)
    assert main(["train", *QUICK, "--out", str(tmp_path), "--overwrite"]) == 130
    assert not RunFiles(path).lock.exists()


LONG = ["--total-steps", "20000", "--warmup-steps", "20000", "--eval-every", "10000", "--eval-episodes", "1",
        "--buffer-size", "500", "--checkpoint-every", "500", "--no-progress"]  # all warm-up: cheap steps


@pytest.mark.slow
def test_a_second_train_of_a_run_in_progress_is_refused_and_sigterm_exits_143(tmp_path):
    code = ("import sys\nfrom ddpg_lib.__main__ import main\n"
            "sys.exit(main(['train', *sys.argv[2:], '--out', sys.argv[1]]))")
    held = tmp_path / "held"
    first = subprocess.Popen([sys.executable, "-c", code, str(tmp_path), *LONG], stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True, env=holding_env(dict(os.environ), held, 1000))
    second = None
    try:
        assert wait_until_held(held, 1, first) == [first.pid]  # training, past its first checkpoint
        assert list(tmp_path.glob("runs/*.ckpt")) and list(tmp_path.glob("runs/*.lock"))
        second = subprocess.Popen([sys.executable, "-c", code, str(tmp_path), *LONG, "--overwrite"],
                                  stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        _, refused = second.communicate(timeout=120)
        assert second.returncode == 2 and "being trained by another process" in refused
        assert f"pid {first.pid}" in refused and first.poll() is None  # the first one trains on, untouched
        first.send_signal(signal.SIGTERM)
        _, err = first.communicate(timeout=120)
        assert first.returncode == 143 and "interrupted by SIGTERM" in err and "--resume" in err
        assert list(tmp_path.glob("runs/*.ckpt")) and not list(tmp_path.glob("runs/*.lock"))
    finally:
        for proc in (first, second):  # a process the old code left training: ours, stopped by its pid
            if proc is not None and proc.poll() is None:
                proc.kill()
                proc.wait()


# -- signals to reproduce reach its runs ---------------------------------------------------------------
GRID = ("import sys\nfrom ddpg_lib.__main__ import main\n"
        "sys.exit(main(['reproduce', 'figure1', '--total-steps', '10000', '--jobs', sys.argv[2], '--out', sys.argv[1],"
        " '--no-progress']))")  # quick mode: all warm-up, a checkpoint every 1000 steps


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    stat = Path(f"/proc/{pid}/stat")
    return not (stat.exists() and stat.read_text().rsplit(")", 1)[1].split()[0] == "Z")  # a zombie has exited


def _as_from_a_terminal() -> None:
    """In the child before it starts: SIGINT and SIGTERM at their defaults, as a shell starts a command. A
    process started while they are ignored inherits that, and the library leaves an ignored signal ignored
    (nohup's meaning); a test runner may have them ignored."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def _owners(runs: Path) -> list[int]:
    """The pids in the runs' locks (a lock being written is skipped)."""
    pids = []
    for lock in runs.glob("*.lock"):
        try:
            pids.append(int(json.loads(lock.read_text())["pid"]))
        except (OSError, ValueError, KeyError):
            pass
    return pids


@pytest.mark.slow
@pytest.mark.parametrize("sig,code,jobs", [(signal.SIGTERM, 143, "2"), (signal.SIGINT, -signal.SIGINT, "2"),
                                           (signal.SIGTERM, 143, "1")], ids=["sigterm", "sigint", "sigterm-one-job"])
# SIGINT: Python's exit for an unhandled Ctrl-C, killed by SIGINT (a shell reports 130, as for train)
def test_a_signal_to_reproduce_reaches_its_runs_which_checkpoint_and_resume(tmp_path, sig, code, jobs):
    env = {**os.environ, "DDPG_LIB_QUICK": "1"}
    held = tmp_path / "held"
    holding = holding_env(env, held, 1500)  # past the first checkpoint
    proc = subprocess.Popen([sys.executable, "-c", GRID, str(tmp_path), jobs], env=holding, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, preexec_fn=_as_from_a_terminal)
    runs, owners = tmp_path / "runs", []
    try:
        held_pids = wait_until_held(held, int(jobs), proc)
        owners = _owners(runs)
        assert sorted(owners) == held_pids  # the runs holding the locks are the ones held
        proc.send_signal(sig)  # to the grid's process alone, as a scheduler or `kill PID` sends it
        _, err = proc.communicate(timeout=300)
        assert proc.returncode == code, err
        assert f"interrupted by {signal.Signals(sig).name}" in err and "run the same command again" in err
        assert not any(_alive(pid) for pid in owners)  # every run stopped with the grid, none runs on unseen
        assert not list(runs.glob("*.lock")) and list(runs.glob("*.ckpt"))
        again = subprocess.run([sys.executable, "-c", GRID, str(tmp_path), jobs], env=env, capture_output=True,
                               text=True, timeout=600)
        assert again.returncode == 0, again.stderr
        assert len([f for f in runs.glob("*.json") if RunResult.load(f).status == "complete"]) == 4
    finally:
        for pid in owners + [proc.pid]:  # a run the old code left running: ours, stopped by its pid
            if _alive(pid):
                os.kill(pid, signal.SIGKILL)


@pytest.mark.slow
def test_a_signal_that_lands_while_a_run_starts_still_reaches_that_run(tmp_path, monkeypatch):
    """The grid lists a run's process only once it has started: a signal handled in between must still be
    forwarded to it, or the grid waits for the whole run and leaves it training."""
    import multiprocessing.context

    from ddpg_lib.experiments import running

    config = TrainConfig(env_id="InvertedPendulumBulletEnv-v0", total_steps=50_000, warmup_steps=50_000,
                         eval_every=50_000, eval_episodes=1, buffer_size=500, checkpoint_every=500)
    workers = running._Workers(2, tmp_path, bar=type("Bar", (), {"update": lambda self, n: None})())
    started = multiprocessing.context.SpawnProcess.start
    pids = []

    def start_then_signal(process):
        started(process)
        pids.append(process.pid)
        workers._forward(signal.SIGTERM, None)  # as if SIGTERM arrived here, before the process is listed

    monkeypatch.setattr(multiprocessing.context.SpawnProcess, "start", start_then_signal)
    with pytest.raises(KeyboardInterrupt) as stopped:
        workers.run([config])
    assert getattr(stopped.value, "signum", None) == signal.SIGTERM
    assert len(pids) == 1 and not _alive(pids[0])
    assert not run_file_path(config, tmp_path).exists()  # stopped, not trained to the end


def test_a_lock_never_has_two_holders(tmp_path):
    """Four threads take and release one run's lock 300 times each, as fast as they can: at no moment do two
    hold it (a holder removes the file before it releases it, and a taker checks that the file it locked is
    still the lock: no one locks a removed file while another locks the new one)."""
    import threading

    run = tmp_path / "run.json"
    holders, most, taken, guard = [0], [0], [0], threading.Lock()

    def take_and_release():
        for _ in range(300):
            with run_lock(run) as mine:
                if mine:
                    with guard:
                        holders[0] += 1
                        most[0], taken[0] = max(most[0], holders[0]), taken[0] + 1
                    time.sleep(0.0002)
                    with guard:
                        holders[0] -= 1

    threads = [threading.Thread(target=take_and_release) for _ in range(4)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert most[0] == 1 and taken[0] > 10  # one holder at a time, and the lock changed hands
    assert sorted(p.name for p in tmp_path.iterdir()) == []  # no lock file left
