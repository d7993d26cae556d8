"""The command line: help, one-line errors for bad values, a tiny train, show."""

from __future__ import annotations

import json
import os
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from ddpg_lib import TrainConfig
from ddpg_lib.__main__ import main

RESULTS = Path(__file__).resolve().parent.parent / "results"

TINY = ["--total-steps", "120", "--eval-every", "60", "--eval-episodes", "1", "--warmup-steps", "40",
        "--log-every", "60", "--buffer-size", "500", "--no-progress"]


def test_help_lists_every_config_field_with_its_doc():
    out = subprocess.run([sys.executable, "-m", "ddpg_lib", "train", "--help"], capture_output=True,
                         text=True, check=True).stdout
    for flag in ("--env-id", "--algo", "--noise-std", "--beta-schedule", "--warmup-steps", "--batch-norm",
                 "--checkpoint-every", "--resume", "--out"):
        assert flag in out
    assert "Soft target update rate" in out
    top = subprocess.run([sys.executable, "-m", "ddpg_lib", "--help"], capture_output=True, text=True,
                         check=True).stdout
    for command in ("train", "show", "reproduce", "report"):
        assert command in top


@pytest.mark.parametrize("args, words", [
    (["train", "--env-id", "Nope-v0"], ["env_id", "gymnasium has no environment"]),
    (["train", "--env-id", "CartPole-v1", "--total-steps", "100"], ["CartPole-v1", "continuous actions"]),
    (["train", "--total-steps", "-5"], ["total_steps", "[1, "]),
    (["train", "--beta-schedule", "linear:0"], ["beta_schedule", "linear:B0:B1"]),
    (["train", "--algo", "td3"], ["algo", "ddpg_per"]),
    (["show", "missing.json"], ["run_file", "missing.json"]),
    (["reproduce", "table1", "--jobs", "0"], ["--jobs"]),
])
def test_bad_values_give_a_one_line_error(capsys, args, words):
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error:") and "\n" not in err and "Traceback" not in err
    for word in words:
        assert word in err


def test_unparseable_values_are_argparse_errors(capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["train", "--total-steps", "ten"])
    assert exit_info.value.code == 2
    assert "invalid int value" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["reproduce", "table9"])


def test_train_then_show(tmp_path, capsys, monkeypatch):
    monkeypatch.delenv("DDPG_LIB_QUICK", raising=False)  # the file name lists the non-default fields
    here = tmp_path / "here"  # the user's working folder
    here.mkdir()
    monkeypatch.chdir(here)
    assert main(["train", "--env-id", "HopperBulletEnv-v0", "--algo", "ddpg_per", "--out", str(tmp_path), *TINY]) == 0
    files = list(tmp_path.glob("runs/*.json"))  # <out>/runs/<run id>.json, as reproduce writes
    assert [f.name for f in files] == ["HopperBulletEnv-v0__ddpg_per__beta-constant_0__total_steps-120__eval_every-60"
                                       "__eval_episodes-1__buffer_size-500__warmup_steps-40__log_every-60__seed0.json"]
    data = json.loads(files[0].read_text())
    assert data["status"] == "complete" and data["config"]["total_steps"] == 120
    assert main(["show", str(files[0])]) == 0
    out = capsys.readouterr().out
    assert "best mean return" in out
    png = here / files[0].with_suffix(".png").name  # where the user is, not beside the run file
    assert png.exists() and png.read_bytes()[:4] == b"\x89PNG" and f"learning curve: {png.name}" in out
    assert not list(files[0].parent.glob("*.png"))  # runs/ left as it was


def test_quick_mode_shortens_the_default_run(tmp_path, monkeypatch):
    monkeypatch.setenv("DDPG_LIB_QUICK", "1")
    assert main(["train", "--env-id", "InvertedPendulum-v5", "--total-steps", "200", "--out", str(tmp_path),
                 "--no-progress"]) == 0
    data = json.loads(next(tmp_path.glob("runs/*.json")).read_text())
    assert data["config"]["eval_episodes"] == 2 and data["config"]["total_steps"] == 200


def _cli_config(*flags: str):
    from ddpg_lib.__main__ import _config_from_args, build_parser

    return _config_from_args(build_parser().parse_args(["train", *flags]))


def test_quick_mode_precedence_is_defaults_preset_quick_then_explicit_flags(monkeypatch):
    """The one rule of ``ddpg_lib.experiments.quick``: the quick values replace the planned ones (defaults,
    preset, a lesson's sizes) and every value given explicitly wins over them, also one equal to a default."""
    from ddpg_lib.experiments.quick import QUICK_RUN, quick_run
    from ddpg_lib.run.config import with_preset

    monkeypatch.setenv("DDPG_LIB_QUICK", "1")
    config = _cli_config("--preset", "td3-repo", "--total-steps", "200", "--warmup-steps", "10000")
    assert config == with_preset("td3-repo", **{**QUICK_RUN, "total_steps": 200, "warmup_steps": 10_000})
    assert config.final_init == "torch" and config.eval_episodes == QUICK_RUN["eval_episodes"]
    assert not _cli_config("--preset", "td3-repo", "--eval-repeat-starts", "false").eval_repeat_starts
    assert quick_run(total_steps=30_000, warmup_steps=10_000, seed=4) == {**QUICK_RUN, "seed": 4}
    monkeypatch.setenv("DDPG_LIB_QUICK", "0")
    assert _cli_config("--preset", "td3-repo") == with_preset("td3-repo")
    assert _cli_config("--total-steps", "200") == TrainConfig(total_steps=200)
    assert quick_run(total_steps=30_000) == {"total_steps": 30_000}


def test_train_help_states_the_quick_mode_precedence():
    out = subprocess.run([sys.executable, "-m", "ddpg_lib", "train", "--help"], capture_output=True, text=True,
                         check=True).stdout
    text = " ".join(out.split())
    assert "the defaults, then --preset, then in quick mode (DDPG_LIB_QUICK=1)" in text
    assert "then every flag given explicitly" in text and "OUT/runs/<run id>.json" in text


@pytest.mark.parametrize("quick", ["0", "1"])
def test_train_prints_the_show_command_to_run_next(tmp_path, capsys, monkeypatch, quick):
    """The README's first run in either mode: the printed ``show`` line runs as printed."""
    monkeypatch.setenv("DDPG_LIB_QUICK", quick)
    monkeypatch.chdir(tmp_path)
    assert main(["train", "--env-id", "InvertedPendulumBulletEnv-v0", *TINY]) == 0
    lines = [line for line in capsys.readouterr().out.splitlines() if line.startswith("next: ")]
    assert len(lines) == 1
    command = shlex.split(lines[0].removeprefix("next: "))
    assert command[:4] == ["python", "-m", "ddpg_lib", "show"]
    assert Path(command[4]).is_file() and Path(command[4]).parent == Path("runs")
    assert main(command[3:]) == 0
    assert "best mean return" in capsys.readouterr().out
    assert Path(Path(command[4]).stem + ".png").is_file() and not Path(command[4]).with_suffix(".png").exists()


def _committed_runs(folder: Path, names: list[str]) -> list[Path]:
    """Copies of committed run files in ``folder``, each newer than the one before it."""
    folder.mkdir()
    copies = []
    for k, name in enumerate(names):
        copy = folder / name
        shutil.copyfile(RESULTS / "runs" / name, copy)
        os.utime(copy, (1_000_000 + k, 1_000_000 + k))
        copies.append(copy)
    return copies


def test_show_takes_a_run_file_a_run_id_or_a_folder(tmp_path, capsys, monkeypatch):
    older, newer = _committed_runs(tmp_path / "runs", ["InvertedPendulumBulletEnv-v0__ddpg__seed1.json",
                                                       "InvertedPendulumBulletEnv-v0__ddpg__seed0.json"])
    monkeypatch.chdir(tmp_path)
    for spec, shown in ((str(older), older), ("runs", newer), (older.stem, older), (f"runs/{newer.stem}", newer),
                        (".", newer), (str(tmp_path), newer)):  # a results folder: the newest in its runs/
        assert main(["show", spec, "--png", str(tmp_path / "curve.png")]) == 0
        out = capsys.readouterr().out
        assert "best mean return" in out
        named = shown if Path(spec).is_absolute() else shown.relative_to(tmp_path)
        assert str(shown) == spec or f"run file: {named}" in out


def test_show_names_an_empty_folder(tmp_path, capsys):
    assert main(["show", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: run_file:") and str(tmp_path) in err


@pytest.mark.parametrize("argv", [["--help"], ["train", "--help"], ["show", "--help"], ["train", "--algo", "td3"],
                                  ["train", "--env-id", "Nope-v0"]])
def test_help_and_argument_errors_import_no_torch_or_simulator(argv):
    """``--help`` and a bad value answer before torch, gymnasium, the simulators or numba load; an unknown
    env id only reads gymnasium's registry (which imports gymnasium, but no simulator and no torch)."""
    heavy = ["torch", "pybullet", "pybullet_envs_gymnasium", "mujoco", "numba"]
    if "--env-id" not in argv:
        heavy.append("gymnasium")
    probe = ("import runpy, sys\n"
             f"sys.argv = ['ddpg_lib', *{argv!r}]\n"
             "try:\n    runpy.run_module('ddpg_lib', run_name='__main__', alter_sys=True)\n"
             "except SystemExit as exit_:\n    code = exit_.code\n"
             f"heavy = [m for m in {heavy!r} if m in sys.modules]\n"
             "print('exit', code, 'heavy', heavy)\n")
    result = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True)
    last = result.stdout.strip().splitlines()[-1]
    assert last == f"exit {0 if '--help' in argv else 2} heavy []", result.stderr


def test_show_of_a_committed_run_leaves_the_results_folder_untouched(tmp_path, capsys, monkeypatch):
    """``show`` on a file in the repository's results/runs/ writes its PNG where the user is."""
    run = RESULTS / "runs" / "InvertedPendulumBulletEnv-v0__ddpg__seed0.json"
    monkeypatch.chdir(tmp_path)
    assert main(["show", str(run)]) == 0
    assert (tmp_path / f"{run.stem}.png").is_file() and not run.with_suffix(".png").exists()


def test_resume_without_a_checkpoint_says_it_starts_afresh(tmp_path, capsys):
    assert main(["train", *TINY, "--out", str(tmp_path), "--resume"]) == 0
    err = capsys.readouterr().err
    assert "--resume: no checkpoint at " in err and "starting afresh" in err


def test_train_help_is_plain_text_that_points_to_the_book():
    out = subprocess.run([sys.executable, "-m", "ddpg_lib", "train", "--help"], capture_output=True, text=True,
                         check=True).stdout
    assert "README" not in out and "``" not in out and ":func:`" not in out and ":class:`" not in out
    assert "book's Protocol page" in " ".join(out.split())


def test_a_mujoco_id_without_mujoco_is_one_line_naming_the_extra(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "mujoco", None)  # import mujoco raises ImportError
    assert main(["train", "--env-id", "InvertedPendulum-v5", *TINY, "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and 'pip install -e ".[mujoco]"' in err and "InvertedPendulum-v5" in err


def test_any_gymnasium_task_with_box_actions_trains_from_the_cli(tmp_path, capsys):
    """Classic control, no simulator package: the task table describes tasks, it is no gate."""
    assert main(["train", "--env-id", "Pendulum-v1", *TINY, "--out", str(tmp_path)]) == 0
    run = json.loads(next(tmp_path.glob("runs/Pendulum-v1__*.json")).read_text())
    assert run["status"] == "complete" and run["simulator"] == "other" and len(run["eval_steps"]) == 2
