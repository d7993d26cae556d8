"""Experiment grids, skip-existing and resume, report tables against hand computation, bootstrap CIs."""

from __future__ import annotations

import csv
import dataclasses
import importlib
import re

import numpy as np
import pytest
from scipy import stats

from ddpg_lib import RunResult, TrainConfig, train
from ddpg_lib.__main__ import main
from ddpg_lib.core.algorithms import ALGORITHMS
from ddpg_lib.experiments import (
    EXPERIMENTS,
    Experiment,
    experiment_configs,
    get_experiment,
    load_runs,
    report,
    reproduce,
    run_configs,
    run_file_path,
    run_id,
    write_outputs,
)
from ddpg_lib.experiments.cells import group_runs
from ddpg_lib.experiments.grids import HOPPER, PENDULUM
from ddpg_lib.experiments.naming import BUDGET_FIELDS, FIELD_ROLES, cell_label
from ddpg_lib.experiments.running import is_done
from ddpg_lib.experiments.statistics import bootstrap_diff_ci, bootstrap_mean_ci, welch_p_value

running_module = importlib.import_module("ddpg_lib.experiments.running")


def test_grids_match_the_report():
    t1 = experiment_configs("table1")
    assert len(t1) == 12 and len({run_id(c) for c in t1}) == 12
    assert {(c.env_id, c.algo, c.beta_schedule) for c in t1} == {
        (e, a, "constant:0") for e in (PENDULUM, HOPPER) for a in ("ddpg", "ddpg_per")}
    assert {c.seed for c in t1} == {0, 1, 2} and all(c.total_steps == 100_000 for c in t1)
    f1 = experiment_configs("figure1")
    assert len(f1) == 12 and {c.beta_schedule for c in f1} == {"constant:0", "linear:0:1", "linear:0.6:1",
                                                              "linear:0:0.1"}
    assert all(c.env_id == PENDULUM and c.algo == "ddpg_per" for c in f1)
    # figure1's constant-0 runs are table1's pendulum DDPG+PER runs: same file, run once
    shared = {run_id(c) for c in f1} & {run_id(c) for c in t1}
    assert shared == {f"{PENDULUM}__ddpg_per__beta-constant_0__seed{s}" for s in range(3)}
    ablation = experiment_configs("ablation")
    assert len(ablation) == 36 and {c.env_id for c in ablation} == {PENDULUM, HOPPER}
    assert {(c.warmup_steps, c.batch_norm) for c in ablation} == {(0, False), (10_000, False), (10_000, True)}
    control = experiment_configs("alpha0")
    assert [(c.env_id, c.algo, c.alpha, c.seed) for c in control] == [(PENDULUM, "ddpg_per", 0.0, s) for s in range(3)]
    assert run_id(control[0]) == f"{PENDULUM}__ddpg_per__beta-constant_0__alpha-0.0__seed0"
    assert len(experiment_configs("table1", seeds=range(10))) == 40
    assert run_id(TrainConfig()) == f"{PENDULUM}__ddpg__seed0"
    with pytest.raises(ValueError, match="unknown experiment"):
        experiment_configs("table2")


def tiny_configs():
    return experiment_configs("figure1", seeds=[0], total_steps=150, eval_every=75, eval_episodes=1,
                              warmup_steps=50, buffer_size=300, log_every=75)[:2]


def test_skip_existing_and_resume_interrupted(tmp_path, monkeypatch):
    configs = tiny_configs()
    reference = train(configs[1], progress=False)

    def interrupt(step, *_):
        if step == 100:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):  # leaves a checkpoint for the second run
        train(configs[1], run_path=run_file_path(configs[1], tmp_path), progress=False, callback=interrupt)
    run_configs(configs[:1], tmp_path, jobs=1, progress=False)
    first_mtime = run_file_path(configs[0], tmp_path).stat().st_mtime_ns
    paths = run_configs(configs, tmp_path, jobs=1, progress=False)  # runs only the interrupted one
    assert all(p.exists() for p in paths) and all(is_done(c, tmp_path) for c in configs)
    assert run_file_path(configs[0], tmp_path).stat().st_mtime_ns == first_mtime
    resumed = RunResult.load(paths[1])
    np.testing.assert_array_equal(resumed.eval_returns, reference.eval_returns)
    np.testing.assert_array_equal(resumed.log["critic_loss"], reference.log["critic_loss"])

    def no_training(*args, **kwargs):
        raise AssertionError("a finished run was trained again")

    monkeypatch.setattr(running_module, "run_one", no_training)
    run_configs(configs, tmp_path, jobs=2, progress=False)


def test_reproduce_follows_the_quick_mode_precedence(monkeypatch):
    """Quick mode's seeds, budget and folder replace the full grid's; the arguments given win over them."""
    from ddpg_lib.experiments.quick import QUICK_BUDGET

    monkeypatch.setenv("DDPG_LIB_QUICK", "1")
    assert running_module._grid_settings(None, 300, None) == ([0], {**QUICK_BUDGET, "total_steps": 300},
                                                             "results_quick")
    assert running_module._grid_settings([1, 2], None, "mine") == ([1, 2], dict(QUICK_BUDGET), "mine")
    monkeypatch.setenv("DDPG_LIB_QUICK", "0")
    assert running_module._grid_settings(None, None, None) == (None, {}, "results")
    assert running_module._grid_settings([3], 500, "mine") == ([3], {"total_steps": 500}, "mine")


def fake_run(config: TrainConfig, means: list[float]) -> RunResult:
    """A complete run whose evaluation means are ``means`` (episodes spread +-1 around each)."""
    run = RunResult(config=config.to_dict(), status="complete")
    for k, m in enumerate(means):
        run.add_evaluation(2000 * (k + 1), np.array([m - 1.0, m, m + 1.0]))
    return run


def test_report_table_numbers_match_a_hand_computation(tmp_path, capsys, monkeypatch):
    monkeypatch.delenv("DDPG_LIB_QUICK", raising=False)  # full-length runs; quick mode pools run lengths
    best = {"ddpg": [800.0, 900.0, 1000.0], "ddpg_per": [1000.0, 1100.0, 1300.0]}
    for algo, values in best.items():
        for seed, b in enumerate(values):
            for env_id in (HOPPER, PENDULUM):
                config = TrainConfig(env_id=env_id, algo=algo, seed=seed)
                fake_run(config, [b / 4, b, b / 2]).save(run_file_path(config, tmp_path))
    written = report(tmp_path)
    # the ablation's default cell, the lap grid's DDPG and PER cells and nstep's n = 1 cells are the same
    # runs: written too
    assert {p.name for p in written} == {"table1", "figure2", "figure1", "ablation", "lap", "nstep"}
    for name in ("table1", "figure2"):
        for f in ("figure.png", "figure.svg", "table.md", "table.csv"):
            assert (tmp_path / name / f).stat().st_size > 0
    rows = list(csv.DictReader(open(tmp_path / "table1" / "table.csv")))
    hopper = next(r for r in rows if r["environment"] == "Hopper")
    assert hopper["DDPG max"] == "900.0 ± 100.0"  # mean, sample std (ddof=1)
    per_std = np.std(best["ddpg_per"], ddof=1)
    assert hopper["DDPG + PER max"] == f"{np.mean(best['ddpg_per']):.1f} ± {per_std:.1f}"
    assert hopper["DDPG final"] == "450.0 ± 50.0"  # the last evaluation is b / 2
    assert hopper["report DDPG"] == "826.9 ± 88.3" and hopper["report DDPG + PER"] == "1062.4 ± 175.6"
    assert hopper["DDPG max: seeds or 95% CI"] == "800.0, 900.0, 1000.0"  # 3 seeds: each one, no interval
    assert hopper["PER − DDPG max (95% CI from 5 seeds)"] == "+233.3"
    p = stats.ttest_ind(best["ddpg"], best["ddpg_per"], equal_var=False).pvalue
    assert hopper["Welch p"] == f"{p:.3f}"
    assert hopper["seeds"] == "3 / 3"
    assert "Hopper" in capsys.readouterr().out
    # figure1 finds only the constant-0 cell (the DDPG+PER pendulum runs)
    f1 = list(csv.DictReader(open(tmp_path / "figure1" / "table.csv")))
    assert [r["setting"] for r in f1] == ["beta constant 0"] and f1[0]["report"] == "succeeded"
    # the lap table compares every cell with DDPG's, with the statistics of Table 1
    lap = [r for r in csv.DictReader(open(tmp_path / "lap" / "table.csv")) if r["task"] == "Hopper"]
    assert [r["setting"] for r in lap] == ["DDPG", "DDPG + PER"]
    assert lap[0]["this − DDPG max (95% CI from 5 seeds)"] == lap[0]["Welch p"] == lap[0]["P(this > DDPG)"] == "-"
    assert lap[1]["this − DDPG max (95% CI from 5 seeds)"] == hopper["PER − DDPG max (95% CI from 5 seeds)"]
    assert (lap[1]["Welch p"], lap[1]["P(this > DDPG)"]) == (hopper["Welch p"], hopper["P(PER > DDPG)"])
    assert lap[1]["max"] == hopper["DDPG + PER max"] and lap[1]["seeds"] == "3"
    # the CLI does the same
    assert main(["report", str(tmp_path)]) == 0


def test_a_cell_with_one_seed_is_reported_and_five_seeds_get_intervals(tmp_path, monkeypatch):
    """A grid whose runs land one by one: a cell with a single seed gets its value and an undefined
    Welch p (no crash); from five seeds on, the maxima and their difference get bootstrap intervals;
    a p-value below 0.001 reads < 0.001."""
    monkeypatch.delenv("DDPG_LIB_QUICK", raising=False)
    for seed in range(5):
        for algo, best in (("ddpg", 100.0 + seed), ("ddpg_per", 900.0 + seed)):
            config = TrainConfig(env_id=HOPPER, algo=algo, seed=seed)
            fake_run(config, [best / 2, best]).save(run_file_path(config, tmp_path))
    lonely = TrainConfig(env_id=PENDULUM, algo="ddpg", seed=0)
    fake_run(lonely, [10.0, 20.0]).save(run_file_path(lonely, tmp_path))
    for seed in (0, 1):
        config = TrainConfig(env_id=PENDULUM, algo="ddpg_per", seed=seed)
        fake_run(config, [30.0, 40.0 + seed]).save(run_file_path(config, tmp_path))
    report(tmp_path)
    rows = {r["environment"]: r for r in csv.DictReader(open(tmp_path / "table1" / "table.csv"))}
    pendulum = rows["InvertedPendulum"]
    assert pendulum["seeds"] == "1 / 2" and pendulum["DDPG max: seeds or 95% CI"] == "20.0"
    assert pendulum["DDPG max"] == "20.0 ± 0.0" and pendulum["Welch p"] == "undefined"
    assert pendulum["PER − DDPG max (95% CI from 5 seeds)"] == "+20.5"
    hopper = rows["Hopper, all seeds"]
    assert hopper["seeds"] == "5 / 5" and hopper["Welch p"] == "< 0.001"
    low, high = (float(v) for v in hopper["DDPG max: seeds or 95% CI"].removeprefix("95% CI [").rstrip("]").split(", "))
    assert 100.0 <= low < 102.0 < high <= 104.0  # the mean of 100..104 is 102
    assert re.fullmatch(r"\+800\.0 \[\+79\d\.\d, \+80\d\.\d\]", hopper["PER − DDPG max (95% CI from 5 seeds)"])
    assert rows["Hopper"]["DDPG max: seeds or 95% CI"] == "100.0, 101.0, 102.0"


def test_extra_seeds_get_their_own_row_beside_seeds_0_to_2(tmp_path):
    """Figures and main rows stay on the protocol's seeds 0-2; a cell with more seeds gets a second
    row over all of them (and only that cell)."""
    best = {"ddpg": [800.0, 900.0, 1000.0, 600.0, 700.0], "ddpg_per": [1000.0, 1100.0, 1300.0]}
    for algo, values in best.items():
        for seed, b in enumerate(values):
            config = TrainConfig(env_id=HOPPER, algo=algo, seed=seed)
            fake_run(config, [b / 4, b]).save(run_file_path(config, tmp_path))
    report(tmp_path)
    rows = list(csv.DictReader(open(tmp_path / "table1" / "table.csv")))
    assert [r["environment"] for r in rows] == ["Hopper", "Hopper, all seeds"]
    assert rows[0]["DDPG max"] == "900.0 ± 100.0" and rows[0]["seeds"] == "3 / 3"
    assert rows[1]["DDPG max"] == f"800.0 ± {np.std(best['ddpg'], ddof=1):.1f}" and rows[1]["seeds"] == "5 / 3"
    assert rows[1]["DDPG + PER max"] == rows[0]["DDPG + PER max"]
    ablation = list(csv.DictReader(open(tmp_path / "ablation" / "table.csv")))
    defaults = f"defaults (warmup_steps={TrainConfig().warmup_steps})"  # the ablation varies warm-up and batch norm
    assert [(r["task"], r["setting"], r["seeds"]) for r in ablation] == [
        ("Hopper, DDPG", defaults, "3"), ("Hopper, DDPG", f"{defaults}, all seeds", "5"),
        ("Hopper, DDPG + PER", defaults, "3")]


def test_bootstrap_ci_shape_and_coverage():
    rng = np.random.default_rng(0)
    x = rng.normal(5.0, 2.0, 50)
    lo, hi = bootstrap_mean_ci(x)
    assert lo < x.mean() < hi
    lo10, hi10 = bootstrap_mean_ci(x[:10])
    assert hi10 - lo10 > hi - lo  # fewer seeds, wider interval
    # Coverage: over 300 synthetic data sets of n = 20 from N(5, 2^2), the 95% interval should hold
    # the true mean about 95% of the time; the percentile bootstrap runs a little low at small n, so
    # accept [0.89, 0.99] (a binomial 99.9% band around 0.94 is about +-0.045).
    hits = 0
    for k in range(300):
        sample = rng.normal(5.0, 2.0, 20)
        lo, hi = bootstrap_mean_ci(sample, n_resamples=2000, seed=k)
        hits += lo <= 5.0 <= hi
    assert 0.89 <= hits / 300 <= 0.99
    # difference of means: brackets the observed difference; excludes 0 for well-separated groups and
    # has about the normal-theory width 2 * 1.96 * sqrt(1/40 + 1/40) = 0.88
    a, b = rng.normal(0, 1, 40), rng.normal(3, 1, 40)
    lo, hi = bootstrap_diff_ci(a, b)
    assert 0 < lo < b.mean() - a.mean() < hi
    assert 0.7 < hi - lo < 1.05
    assert welch_p_value(a, b) < 1e-6 and np.isnan(welch_p_value([1.0], [2.0]))
    with pytest.raises(ValueError, match="level"):
        bootstrap_mean_ci(x, level=1.5)


@pytest.mark.slow
def test_quick_reproduce_end_to_end(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("DDPG_LIB_QUICK", "1")
    assert main(["reproduce", "figure1", "--total-steps", "300", "--jobs", "2", "--out", str(tmp_path),
                 "--no-progress"]) == 0
    runs = sorted((tmp_path / "runs").glob("*.json"))
    assert len(runs) == 4
    assert all(RunResult.load(p).config["total_steps"] == 300 for p in runs)
    rows = list(csv.DictReader(open(tmp_path / "figure1" / "table.csv")))
    assert [r["setting"] for r in rows] == ["beta constant 0", "beta linear 0 1", "beta linear 0.6 1",
                                            "beta linear 0 0.1"]
    assert (tmp_path / "figure1" / "figure.png").exists()
    assert "beta linear 0 0.1" in capsys.readouterr().out
    pybullet = {"table1", "figure2", "figure1", "ablation", "alpha0", "lap", "td3repo", "td3repo_onebyone",
                "td3repo_onebyone_ddpg", "nstep"}
    beyond = {"locomotion_mujoco"}  # the report's future work on MuJoCo alone
    assert set(EXPERIMENTS) == pybullet | {name + "_mujoco" for name in pybullet} | beyond
    with pytest.raises(ValueError, match="no complete run files"):
        report(tmp_path / "empty")


def test_find_results_dir_looks_upwards(tmp_path):
    from ddpg_lib.lessons.paths import find_results_dir

    (tmp_path / "results" / "runs").mkdir(parents=True)
    (tmp_path / "notebooks").mkdir()
    assert find_results_dir(tmp_path / "notebooks") == (tmp_path / "results").resolve()
    # from a folder with no results/ above it, the repository of the installed library is found
    assert (find_results_dir("/") / "runs").is_dir()


def test_probability_of_improvement_counts_pairs():
    from ddpg_lib.experiments.statistics import probability_of_improvement

    # b beats a in 6 of the 9 pairs and ties in 2 (counted half): 7 / 9
    assert probability_of_improvement([1.0, 2.0, 3.0], [2.0, 3.0, 5.0]) == pytest.approx(7 / 9)
    assert probability_of_improvement([1000.0] * 3, [1000.0] * 3) == 0.5
    assert probability_of_improvement([0.0], [1.0, 2.0]) == 1.0
    with pytest.raises(ValueError, match="at least one"):
        probability_of_improvement([], [1.0])


@pytest.mark.parametrize("quick", ["0", "1"])
def test_cells_keep_runs_of_their_own_length(tmp_path, monkeypatch, quick):
    """The 40k one-at-a-time runs and the 100k Table 1 runs share settings; each table takes its own."""
    monkeypatch.setenv("DDPG_LIB_QUICK", quick)
    for seed in range(2):
        for steps, best in ((100_000, 900.0), (40_000, 40.0)):
            config = TrainConfig(algo="ddpg_per", seed=seed, total_steps=steps)
            fake_run(config, [best / 2, best]).save(run_file_path(config, tmp_path))
    runs = load_runs(tmp_path)
    table1 = {c.algo: m for c, m in group_runs(EXPERIMENTS["table1"], runs) if c.env_id == PENDULUM}
    onebyone = group_runs(EXPERIMENTS["td3repo_onebyone"], runs)[0][1]  # its defaults cell
    assert [r.best for r in table1["ddpg_per"]] == [900.0, 900.0]
    assert [r.best for r in onebyone] == [40.0, 40.0]
    assert all(not members for _, members in group_runs(EXPERIMENTS["td3repo_onebyone"], runs)[1:])


# -- each experiment's layout, from its own attributes ----------------------------------------------------
def _changed_fields(config: TrainConfig, fields: tuple[str, ...]) -> set[str]:
    defaults = TrainConfig()
    return {k for k in fields if getattr(config, k) != getattr(defaults, k)}


@pytest.mark.parametrize("name", sorted(EXPERIMENTS))
def test_cell_labels_are_derived_from_each_experiments_configs(name):
    experiment = EXPERIMENTS[name]
    templates = experiment.configs(seeds=[0])
    labels = [cell_label(c, experiment) for c in templates]
    assert len(set(labels)) == len(labels)  # no two cells of a figure share a curve
    for config, (panel, curve) in zip(templates, labels):
        assert panel.startswith(config.env_id.replace("BulletEnv-v0", "").replace("-v5", ""))
        assert ("(MuJoCo)" in panel) == config.env_id.endswith("-v5")
        if experiment.curves == "algo":
            assert curve == ALGORITHMS[config.algo].label
        elif experiment.curves == "beta":
            assert curve == "beta " + config.beta_schedule.replace(":", " ")
        else:  # the fields the cell changes from the defaults, each with its value; else the defaults
            assert panel.endswith(ALGORITHMS[config.algo].label) and experiment.varied
            changed = _changed_fields(config, experiment.varied)
            if changed:
                assert curve == ", ".join(f"{k}={getattr(config, k)}" for k in sorted(changed))
            else:
                assert curve.startswith("defaults")
                for k in experiment.varied:
                    default = getattr(TrainConfig(), k)
                    is_number = isinstance(default, (int, float)) and not isinstance(default, bool)
                    assert (f"{k}={default}" in curve) == is_number


def test_default_cell_labels_follow_the_defaults(monkeypatch):
    """A changed default shows in the label at once: nothing about it is typed in."""
    from ddpg_lib.experiments import naming

    ablation = EXPERIMENTS["ablation"]
    default_cell = next(c for c in ablation.configs(seeds=[0]) if not _changed_fields(c, ablation.varied))
    assert cell_label(default_cell, ablation)[1] == "defaults (warmup_steps=10000)"
    onebyone = EXPERIMENTS["td3repo_onebyone"]
    assert cell_label(onebyone.configs(seeds=[0])[0], onebyone)[1] == "defaults"

    def other_defaults(**kw):  # TrainConfig as it would be with a 5k warm-up by default
        return TrainConfig(**{"warmup_steps": 5_000, **kw})

    monkeypatch.setattr(naming, "TrainConfig", other_defaults)
    assert naming.variant_label(other_defaults(), ablation.varied) == "defaults (warmup_steps=5000)"
    assert naming.variant_label(other_defaults(warmup_steps=0), ablation.varied) == "warmup_steps=0"


def test_layout_attributes_replace_name_checks(tmp_path, monkeypatch):
    # versus tables show the report's Table 1 numbers; figure1's per-cell table its outcomes
    versus = {"table1", "figure2", "td3repo"}
    assert {n for n, e in EXPERIMENTS.items() if e.versus} == versus | {n + "_mujoco" for n in versus} | {
        "locomotion_mujoco"}  # DDPG beside DDPG + PER on HalfCheetah and Walker2d
    assert all(e.report_returns is not None for e in EXPERIMENTS.values() if e.versus and e.simulator == "pybullet")
    assert {n for n, e in EXPERIMENTS.items() if e.report_outcomes} == {"figure1"}
    assert set(EXPERIMENTS["figure1"].report_outcomes) == set(EXPERIMENTS["figure1"].schedules)
    # an experiment sharing another's runs has the same grid, and reproducing that one writes both
    for e in EXPERIMENTS.values():
        if e.runs_of is not None:
            assert EXPERIMENTS[e.runs_of].configs(seeds=range(5)) == e.configs(seeds=range(5))
    written = []
    monkeypatch.setattr(running_module, "run_configs", lambda configs, out_dir, **kw: [])
    monkeypatch.setattr(running_module, "write_outputs", lambda name, out_dir, runs: written.append(name))
    for name, expected in [("table1", ["table1", "figure2"]), ("all", ["table1", "figure1", "figure2"]),
                           ("figure2", ["figure2"]), ("ablation", ["ablation"])]:
        for simulator, suffix in (("pybullet", ""), ("mujoco", "_mujoco")):
            written.clear()
            reproduce(name, out_dir=tmp_path, progress=False, simulator=simulator)
            assert written == [n + suffix for n in expected]
    # a layout that cannot be drawn is refused where the experiment is declared
    with pytest.raises(ValueError, match="curves must be one of"):
        Experiment("x", "x", envs=(PENDULUM,), curves="seed")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="variants"):
        Experiment("x", "x", envs=(PENDULUM,), variants=((("alpha", 0.0),),))  # curves would collide
    with pytest.raises(ValueError, match="versus"):
        Experiment("x", "x", envs=(PENDULUM,), report_returns={})


def test_table_note_states_each_experiments_own_protocol():
    from ddpg_lib.experiments.reporting import table_note

    assert "10-episode mean" in table_note(EXPERIMENTS["table1"]) and "~50 noisy" in table_note(EXPERIMENTS["table1"])
    assert "~20 noisy" in table_note(EXPERIMENTS["td3repo_onebyone"])  # its runs are 40k steps


@pytest.mark.parametrize("call", [lambda: experiment_configs("table2"), lambda: get_experiment("table2"),
                                  lambda: reproduce("table2"), lambda: write_outputs("table2", "results")])
def test_unknown_experiment_is_one_clear_value_error(call):
    with pytest.raises(ValueError) as err:
        call()
    message = str(err.value)
    assert message.startswith("unknown experiment 'table2'; choose from ")
    assert all(repr(name) in message for name in EXPERIMENTS) and "'all'" in message


def test_field_roles_have_one_home():
    names = {f.name for f in dataclasses.fields(TrainConfig)}
    assert set(FIELD_ROLES) <= names  # a renamed field cannot silently fall back to "setting"
    assert set(FIELD_ROLES.values()) == {"grid", "seed", "budget", "execution"}
    assert set(BUDGET_FIELDS) == {k for k, role in FIELD_ROLES.items() if role != "grid"}
    # quick mode changes budget fields only, so quick runs fall into the same cells as full ones
    assert set(running_module.QUICK_BUDGET) <= set(BUDGET_FIELDS)
    # execution fields are in no run id; a budget field is tagged
    config = TrainConfig(device="cuda", torch_threads=4, checkpoint_every=0)
    assert run_id(config) == run_id(TrainConfig())
    assert "total_steps-40000" in run_id(TrainConfig(total_steps=40_000))


def test_markdown_table_escapes_a_pipe_in_a_header_or_a_cell():
    from ddpg_lib.experiments import markdown_table

    table = markdown_table([{"mean |δ|": "a|b", "n": 1}, {"mean |δ|": 2.5, "n": None}])
    assert table == "| mean \\|δ\\| | n |\n|---|---|\n| a\\|b | 1 |\n| 2.5 | None |\n"
    assert all(line.replace("\\|", "").count("|") == 3 for line in table.splitlines())  # two columns each
    assert markdown_table([]) == "(no complete runs)\n"
