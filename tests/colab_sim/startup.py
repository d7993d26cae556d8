"""IPython startup file of the Colab simulation: Colab has ``google.colab`` imported before the first
cell. With ``COLAB_SIM_NO_PYBULLET=1`` pybullet cannot be imported, as on a Python without its wheel."""

import os
import sys

import google.colab  # noqa: F401

if os.environ.get("COLAB_SIM_NO_PYBULLET") == "1":
    class _NoPybullet:
        def find_spec(self, name, path=None, target=None):
            if name.split(".")[0] in ("pybullet", "pybullet_envs_gymnasium", "pybullet_data"):
                raise ImportError(f"{name} is not installable here (Colab simulation without pybullet)")
            return None

    sys.meta_path.insert(0, _NoPybullet())
