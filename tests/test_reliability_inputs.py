"""Nothing silently wrong at the API, round two: ``scripts/set_repo.py`` cannot break the checkout, a malformed batch is
refused where it is built (never broadcast), bad sizes and seeds are named instead of ending in raw torch or
numpy errors, and the widgets refuse NaN, empty and out-of-range values."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from ddpg_lib import DDPG, Batch, LossAdjustedReplayBuffer, PrioritizedReplayBuffer, ReplayBuffer

REPO = Path(__file__).resolve().parent.parent
SLUG = "ddpg-per/ddpg-per"
SETUP_SOURCE = Path("ddpg_lib", "lessons", "notebook_setup.py")  # holds REPO_SLUG: set_repo.py edits it last
SCRIPT = Path("scripts", "set_repo.py")


# -- scripts/set_repo.py, always on a copy of the files it edits ---------------------------------------------------
@pytest.fixture
def checkout(tmp_path) -> Path:
    """A copy of ``scripts/set_repo.py`` and what it edits: the slug's source, the README and the lessons."""
    root = tmp_path / "repo"
    (root / "ddpg_lib" / "lessons").mkdir(parents=True)
    (root / "scripts").mkdir()
    shutil.copy(REPO / SETUP_SOURCE, root / SETUP_SOURCE)
    shutil.copy(REPO / SCRIPT, root / SCRIPT)
    shutil.copy(REPO / "README.md", root / "README.md")
    shutil.copytree(REPO / "notebooks", root / "notebooks", ignore=shutil.ignore_patterns(".*", "__pycache__"))
    return root


def _files(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def set_repo(root: Path, *args: str, prelude: str = "") -> subprocess.CompletedProcess:
    """``scripts/set_repo.py`` of the copy, so that even a broken version can only touch the copy."""
    script = root / SCRIPT
    code = (f"import runpy, sys\n{prelude}\nsys.argv = [{str(script)!r}, *sys.argv[1:]]\n"
            f"runpy.run_path({str(script)!r}, run_name='__main__')")
    return subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, cwd=root)


BAD_SLUGS = ['me/ddpg "per"', "me/ddpg'per", 'me"/x', "me/na me", "me/x\ny", "me/x\\y", "me/<x>", "me/näme",
             "-me/x", "me-/x", "m--e/x", "m_e/x", "a" * 40 + "/x", "me/" + "x" * 101, "me/.", "me/..", "me/x.git",
             "me", "a/b/c", "/name", "owner/", "me/x y"]


@pytest.mark.parametrize("slug", BAD_SLUGS)
def test_set_repo_refuses_a_slug_github_would_not_take_and_writes_nothing(checkout, slug):
    before = _files(checkout)
    result = set_repo(checkout, slug)
    assert result.returncode == 2, result.stdout + result.stderr
    err = result.stderr.strip()
    assert err.startswith("error:") and "slug" in err and "\n" not in err and "Traceback" not in err
    assert _files(checkout) == before


def test_set_repo_keeps_every_file_valid_and_can_be_undone(checkout):
    before = _files(checkout)
    result = set_repo(checkout, "Me-2/my.fork_x")
    assert result.returncode == 0, result.stderr
    updated = [line.removeprefix("updated ") for line in result.stdout.splitlines()]
    # its own source last
    assert updated[-1].endswith("notebook_setup.py") and any(u.endswith(".ipynb") for u in updated)
    for notebook in (checkout / "notebooks").glob("*.ipynb"):
        text = notebook.read_text()
        assert SLUG not in text and "Me-2/my.fork_x" in text
        json.loads(text)
    source = (checkout / SETUP_SOURCE).read_text()
    compile(source, "notebook_setup.py", "exec")
    assert 'REPO_SLUG = "Me-2/my.fork_x"' in source
    assert set_repo(checkout, SLUG).returncode == 0  # the command still runs, and undoes itself
    assert _files(checkout) == before


def test_set_repo_writes_each_file_atomically(checkout):
    notebook = next((checkout / "notebooks").glob("*.ipynb"))
    inode = notebook.stat().st_ino
    assert set_repo(checkout, "me/fork").returncode == 0
    assert notebook.stat().st_ino != inode  # a new file renamed into place, not the old one rewritten
    assert not [p for p in checkout.rglob(".*.tmp")]


def test_set_repo_interrupted_by_a_full_disk_leaves_whole_files_and_a_rerun_finishes(checkout):
    before = _files(checkout)
    flaky = ("import ddpg_lib.run.files as files\nreal, calls = files.atomic_write_text, []\n"
             "def flaky(path, text):\n    calls.append(path)\n"
             "    if len(calls) == 3:\n        raise OSError(28, 'No space left on device', str(path))\n"
             "    real(path, text)\nfiles.atomic_write_text = flaky")
    result = set_repo(checkout, "me/fork", prelude=flaky)
    assert result.returncode == 2 and result.stderr.strip().startswith("error:")
    after = _files(checkout)
    setup = "ddpg_lib/lessons/notebook_setup.py"
    assert after[setup] == before[setup]  # written last: not yet
    for name, text in after.items():
        if name.endswith(".ipynb"):
            json.loads(text)  # every notebook whole, changed or not
    assert set_repo(checkout, "me/fork").returncode == 0  # the rerun finds the old slug and ends the job
    assert not any(SLUG.encode() in text for text in _files(checkout).values())


def test_set_repo_usage_is_one_line(checkout):
    for args in ([], ["me/x", "extra"], ["set-repo", "me/x"]):
        result = set_repo(checkout, *args)
        assert result.returncode == 2 and result.stderr.strip().startswith("usage:")


# -- batches are checked where they are built --------------------------------------------------------------
def _fields(n=8, obs_dim=3, act_dim=1) -> dict:
    rng = np.random.default_rng(0)
    return dict(obs=rng.standard_normal((n, obs_dim)).astype(np.float32),
                action=rng.uniform(-1, 1, (n, act_dim)).astype(np.float32),
                reward=rng.standard_normal(n).astype(np.float32),
                next_obs=rng.standard_normal((n, obs_dim)).astype(np.float32),
                terminated=np.zeros(n, np.float32), weights=np.ones(n, np.float32), indices=np.arange(n))


BAD_BATCHES = [
    ("reward", np.zeros(1, np.float32)), ("reward", np.zeros((8, 1), np.float32)), ("weights", np.ones(1, np.float32)),
    ("terminated", np.zeros(1, np.float32)), ("terminated", np.zeros(9, np.float32)),
    ("next_obs", np.zeros((7, 3), np.float32)), ("next_obs", np.zeros((8, 4), np.float32)),
    ("action", np.zeros(8, np.float32)), ("obs", np.zeros((8, 3))), ("reward", [0.0] * 8),
    ("indices", np.arange(8.0)), ("weights", torch.ones(8)), ("obs", np.float32(0.0)),
    ("indices", np.arange(4)), ("discount", np.ones(8)), ("discount", np.ones(7, np.float32)),
    ("discount", [0.99] * 8),
]


@pytest.mark.parametrize("name,value", BAD_BATCHES, ids=[f"{n}-{k}" for k, (n, _) in enumerate(BAD_BATCHES)])
def test_a_malformed_batch_is_refused_where_it_is_built_naming_the_field(name, value):
    with pytest.raises((TypeError, ValueError), match=f"batch.{name}"):
        Batch(**{**_fields(), name: value})


def test_a_one_step_batch_has_no_discount_and_an_n_step_batch_one_float32_per_row():
    assert Batch(**_fields()).discount is None
    assert Batch(**_fields(), discount=np.full(8, 0.99**3, np.float32)).discount.shape == (8,)


def test_an_empty_batch_is_refused():
    with pytest.raises(ValueError, match="at least one transition"):
        Batch(**_fields(n=0))


def test_a_batch_cannot_be_changed_after_its_check():
    batch = Batch(**_fields())
    with pytest.raises(AttributeError):
        batch.reward = np.zeros(1, np.float32)


@pytest.mark.parametrize("obs_dim,act_dim,word", [(4, 1, "obs_dim=3"), (3, 2, "act_dim=1")])
def test_update_refuses_a_batch_of_other_sizes_and_leaves_the_agent_as_it_was(obs_dim, act_dim, word):
    agent = DDPG(3, 1, [-1.0], [1.0])
    before = [p.detach().clone() for p in agent.critic.parameters()]
    with pytest.raises(ValueError, match=word):
        agent.update(Batch(**_fields(obs_dim=obs_dim, act_dim=act_dim)))
    with pytest.raises(TypeError, match="batch must be a Batch"):
        agent.update(_fields())
    assert all(torch.equal(a, b) for a, b in zip(before, agent.critic.parameters()))


@pytest.mark.parametrize("cls", [ReplayBuffer, PrioritizedReplayBuffer, LossAdjustedReplayBuffer],
                         ids=["uniform", "per", "lap"])
def test_the_buffers_batches_pass_the_check_and_the_update(cls):
    buf = cls(16, 3, 1, seed=0)
    for k in range(10):
        buf.add([k, 0.0, 1.0], [0.1], float(k), [k + 1.0, 0.0, 1.0], k == 9)
    batch = buf.sample(8, beta=0.4)
    assert len(batch) == 8
    DDPG(3, 1, [-1.0], [1.0]).update(batch)


# (a call, a word its error must contain): each ended in a raw torch or numpy error, or in none
BAD_CALLS = {
    "obs_dim 0": (lambda: DDPG(0, 1, [-1.0], [1.0]), "obs_dim"),
    "obs_dim negative": (lambda: DDPG(-1, 1, [-1.0], [1.0]), "obs_dim"),
    "obs_dim a float": (lambda: DDPG(1.5, 1, [-1.0], [1.0]), "obs_dim"),
    "obs_dim huge": (lambda: DDPG(10**9, 1, [-1.0], [1.0]), "obs_dim"),
    "act_dim 0": (lambda: DDPG(3, 0, [], []), "act_dim"),
    "config a string": (lambda: DDPG(3, 1, [-1.0], [1.0], config="fast"), "config"),
    "seed a string": (lambda: DDPG(3, 1, [-1.0], [1.0], seed="a"), "seed"),
    "seed negative": (lambda: DDPG(3, 1, [-1.0], [1.0], seed=-1), "seed"),
    "act with a short obs": (lambda: DDPG(3, 1, [-1.0], [1.0]).act([1.0, 2.0]), "obs"),
    "act with a nan obs": (lambda: DDPG(3, 1, [-1.0], [1.0]).act([np.nan, 0.0, 0.0]), "obs"),
    "act with text": (lambda: DDPG(3, 1, [-1.0], [1.0]).act("abc"), "obs"),
    "buffer capacity huge": (lambda: ReplayBuffer(10**12, 3, 1), "capacity"),
    "buffer obs_dim huge": (lambda: ReplayBuffer(10, 10**12, 1), "obs_dim"),
    "buffer capacity a float": (lambda: ReplayBuffer(10.0, 3, 1), "capacity"),
    "buffer seed negative": (lambda: ReplayBuffer(10, 3, 1, seed=-1), "seed"),
    "buffer seed a float": (lambda: PrioritizedReplayBuffer(10, 3, 1, seed=0.5), "seed"),
    "sample huge": (lambda: _filled(ReplayBuffer).sample(10**12), "batch_size"),
    "per sample huge": (lambda: _filled(PrioritizedReplayBuffer).sample(10**10), "batch_size"),
    "buffer state missing a key": (lambda: _filled(ReplayBuffer).load_state_dict({"capacity": 10}), "size"),
    "buffer state not a dict": (lambda: _filled(PrioritizedReplayBuffer).load_state_dict([1, 2]), "state"),
}


def _filled(cls):
    buf = cls(10, 3, 1, seed=0)
    buf.add([0.0] * 3, [0.0], 0.0, [0.0] * 3, False)
    return buf


@pytest.mark.parametrize("call", sorted(BAD_CALLS))
def test_bad_api_input_is_an_error_naming_the_argument(call):
    make, word = BAD_CALLS[call]
    with pytest.raises((TypeError, ValueError), match=word):
        make()


# -- widgets --------------------------------------------------------------------------------------------
BAD_WIDGETS = {
    "no td errors": (lambda w: w.alpha_widget([]), "td_errors"),
    "nan td error": (lambda w: w.alpha_widget([1.0, np.nan]), "td_errors"),
    "infinite td error": (lambda w: w.beta_widget([1.0, np.inf]), "td_errors"),
    "text td errors": (lambda w: w.beta_widget(["a", "b"]), "td_errors"),
    "nan alpha": (lambda w: w.beta_widget([1.0, 2.0], alpha=np.nan), "alpha"),
    "negative alpha": (lambda w: w.beta_widget([1.0, 2.0], alpha=-0.5), "alpha"),
    "nan slider end": (lambda w: w.SliderPlot(_draw, {"x": (0.0, np.nan, 0.1, 0.5)}), "max"),
    "negative step": (lambda w: w.SliderPlot(_draw, {"x": (0.0, 1.0, -0.1, 0.5)}), "step"),
    "zero step": (lambda w: w.SliderPlot(_draw, {"x": (0.0, 1.0, 0.0, 0.5)}), "step"),
    "default below min": (lambda w: w.SliderPlot(_draw, {"x": (0.0, 1.0, 0.1, -0.5)}), "default"),
    "min above max": (lambda w: w.SliderPlot(_draw, {"x": (1.0, 0.0, 0.1, 0.5)}), "min"),
    "nan default": (lambda w: w.SliderPlot(_draw, {"x": (0.0, 1.0, 0.1, np.nan)}), "default"),
}


def _draw(fig, **values):
    fig.subplots().plot([0, 1], [0, 1])


@pytest.mark.parametrize("bad", sorted(BAD_WIDGETS))
def test_widgets_refuse_nan_empty_and_out_of_range_values(bad):
    pytest.importorskip("ipywidgets")
    from ddpg_lib.lessons import widgets

    make, word = BAD_WIDGETS[bad]
    with pytest.raises((TypeError, ValueError), match=word):
        make(widgets)


def test_a_slider_set_to_nan_through_the_api_is_refused_not_drawn():
    pytest.importorskip("ipywidgets")
    from ddpg_lib.lessons.widgets import alpha_widget

    plot = alpha_widget([1.0, 2.0, 3.0])
    picture = plot.image.value
    with pytest.raises(ValueError, match="slider 'alpha'"):  # ipywidgets clamps to the range, but lets NaN in
        plot.sliders["alpha"].value = float("nan")
    with pytest.raises(ValueError, match="slider 'alpha'"):
        plot.render()
    assert plot.image.value == picture  # the last good picture stays
