"""The package loads its heavy parts on first use: ``import ddpg_lib`` and the argument checks
bring in neither torch nor numba, and the public names still import as before."""

from __future__ import annotations

import subprocess
import sys

import ddpg_lib


def _run(code: str) -> str:
    """The last line printed by ``code`` in a fresh interpreter."""
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return result.stdout.strip().splitlines()[-1]


def test_public_names_are_listed_and_import():
    assert set(ddpg_lib.__all__) == set(ddpg_lib._EXPORTS) | {"__version__"}
    assert set(ddpg_lib.__all__) <= set(dir(ddpg_lib))
    from ddpg_lib import DDPG, SumTree, TrainConfig, train
    from ddpg_lib.core.agent import DDPG as agent_ddpg
    from ddpg_lib.run.training import train as training_train

    assert DDPG is agent_ddpg and train is training_train
    assert SumTree.__module__ == "ddpg_lib.core.sum_tree" and TrainConfig.__module__ == "ddpg_lib.run.config"
    assert {name: getattr(ddpg_lib, name) for name in ddpg_lib.__all__}  # every listed name resolves


def test_a_layer_name_imports_the_layer_and_its_modules_import_as_usual():
    assert _run("import ddpg_lib\nprint(ddpg_lib.core.__name__)") == "ddpg_lib.core"
    assert _run("import ddpg_lib.core.sum_tree\nprint(ddpg_lib.core.sum_tree.SumTree.__name__)") == "SumTree"


def test_an_unknown_name_is_an_attribute_error():
    try:
        ddpg_lib.NoSuchThing  # noqa: B018
    except AttributeError as err:
        assert "NoSuchThing" in str(err)
    else:
        raise AssertionError("expected AttributeError")


def test_import_loads_no_torch_until_a_public_name_is_used():
    code = ("import sys, ddpg_lib\n"
            "before = 'torch' in sys.modules\n"
            "from ddpg_lib import DDPG\n"
            "print(before, 'torch' in sys.modules)")
    assert _run(code) == "False True"


def test_config_checks_load_no_numba_and_array_checks_compile_on_first_use():
    code = ("import sys\n"
            "from ddpg_lib import TrainConfig\n"
            "from ddpg_lib.core import validation\n"
            "TrainConfig(algo='ddpg_per', beta_schedule='linear:0:1')\n"
            "before = 'numba' in sys.modules\n"
            "wrapper = validation._all_within\n"
            "validation.finite_array('x', [1.0, 2.0])\n"
            "try:\n    validation.finite_array('x', [1.0, float('nan')])\nexcept ValueError:\n    refused = True\n"
            "print(before, validation._all_within is not wrapper, 'numba' in sys.modules, refused)")
    assert _run(code) == "False True True True"
