"""Golden runs: short training runs whose evaluation returns and final networks are stored in
``tests/golden/``. Code changes that must not alter what a run computes are checked against them
bit for bit (``tests/test_golden.py``).

What a CPU computes depends on torch's kernel dispatch: ATen picks a vector width (``DEFAULT``,
``AVX2``, ``AVX512``) and MKL a code path from the processor it finds, and each rounds differently. So
every golden run is made and checked in a process of its own with that dispatch pinned (``PINNED_ENV``:
ATen's scalar kernels, MKL's conditional numerical reproducibility in its compatible mode, one thread,
oneDNN off). Measured on an AVX2 machine (``python tests/golden_runs.py --matrix``): without the pins
the same case gives a different result for each ATen capability and each ``MKL_CBWR``; with them it
gives one result whatever numpy's, MKL's and numba's instruction sets are limited to. The files record
the torch version and the pins that made them: another torch may round differently, and the test says
so instead of a bare mismatch.

Regenerate only in a commit that changes the computation on purpose, and say so in that commit:
``python tests/golden_runs.py [CASE ...]`` (a new case alone: name it).
"""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

GOLDEN_DIR = Path(__file__).resolve().parent / "golden"
CASES = {
    f"{env}__{algo}": dict(env_id=env, algo=algo)
    for env in ("InvertedPendulumBulletEnv-v0", "HopperBulletEnv-v0") for algo in ("ddpg", "ddpg_per")
}
# The opt-in independent generators of the agent and the buffer (TrainConfig.independent_rngs).
CASES["InvertedPendulumBulletEnv-v0__ddpg_per__independent_rngs"] = dict(
    env_id="InvertedPendulumBulletEnv-v0", algo="ddpg_per", independent_rngs=True)
# LAP and PAL (their own buffer and critic loss), and the td3-repo preset's five details at once.
for _algo in ("ddpg_lap", "ddpg_pal"):
    CASES[f"InvertedPendulumBulletEnv-v0__{_algo}"] = dict(env_id="InvertedPendulumBulletEnv-v0", algo=_algo)
CASES["InvertedPendulumBulletEnv-v0__ddpg_per__preset-td3-repo"] = dict(
    env_id="InvertedPendulumBulletEnv-v0", algo="ddpg_per", preset="td3-repo")
SHORT = dict(total_steps=1_500, warmup_steps=500, eval_every=500, eval_episodes=2, buffer_size=5_000,
             log_every=500, checkpoint_every=0)

# The dispatch every golden run is made and checked under; oneDNN is switched off in the process itself.
PINNED_ENV = {"ATEN_CPU_CAPABILITY": "default", "MKL_CBWR": "COMPATIBLE", "OMP_NUM_THREADS": "1",
              "MKL_NUM_THREADS": "1"}
# What --matrix varies: the unpinned dispatch, and, under the pins, the instruction sets that another CPU
# would give numpy, MKL and numba.
UNPINNED = {"this CPU's default": {}, "ATen default": {"ATEN_CPU_CAPABILITY": "default"},
            "ATen avx2": {"ATEN_CPU_CAPABILITY": "avx2"}, "ATen avx512": {"ATEN_CPU_CAPABILITY": "avx512"},
            "MKL_CBWR=COMPATIBLE": {"MKL_CBWR": "COMPATIBLE"}, "MKL_CBWR=AVX": {"MKL_CBWR": "AVX"},
            "MKL_CBWR=AVX2": {"MKL_CBWR": "AVX2"}}
UNDER_PINS = {"pinned": {}, "pinned, numpy without x86-64-v3": {"NPY_DISABLE_CPU_FEATURES": "X86_V3"},
              "pinned, MKL limited to SSE4.2": {"MKL_ENABLE_INSTRUCTIONS": "SSE4_2"},
              "pinned, numba for a generic CPU": {"NUMBA_CPU_NAME": "generic"}}


def golden_config(case: str):
    from ddpg_lib import TrainConfig
    from ddpg_lib.run.config import with_preset

    fields = dict(CASES[case])
    preset = fields.pop("preset", None)
    if preset is None:
        return TrainConfig(**fields, **SHORT)
    return with_preset(preset, **fields, **SHORT)


def network_digest(agent) -> str:
    """sha256 over every parameter and buffer of the four networks, in a fixed order."""
    digest = hashlib.sha256()
    for net in (agent.actor, agent.critic, agent.actor_target, agent.critic_target):
        for name, tensor in net.state_dict().items():
            digest.update(name.encode())
            digest.update(tensor.detach().cpu().contiguous().numpy().tobytes())
    return digest.hexdigest()


def run_case_here(case: str) -> dict:
    """Train the case in this process and return what is compared: eval returns, losses, the network digest."""
    import torch

    from ddpg_lib import train

    torch.set_num_threads(1)
    agents = []

    def keep_agent(step, agent, buffer):
        if step == SHORT["total_steps"]:
            agents.append(agent)

    run = train(golden_config(case), progress=False, callback=keep_agent)
    return {"torch_version": torch.__version__, "cpu_capability": torch.backends.cpu.get_cpu_capability(),
            "eval_steps": run.eval_steps, "eval_returns": run.eval_returns.tolist(),
            "critic_loss": run.log["critic_loss"], "mean_q": run.log["mean_q"],
            "networks_sha256": network_digest(agents[0])}


def run_case(case: str, env: dict[str, str] | None = None, pinned: bool = True) -> dict:
    """Train the case in a fresh process: under ``PINNED_ENV`` (plus ``env``), or unpinned with ``env`` alone."""
    child_env = {k: v for k, v in os.environ.items() if k not in PINNED_ENV}
    child_env.update(PINNED_ENV if pinned else {}, **(env or {}))
    flag = "--child-pinned" if pinned else "--child"
    done = subprocess.run([sys.executable, __file__, flag, case], env=child_env, capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError(f"golden case {case}: its process exited {done.returncode}\n{done.stderr[-3000:]}")
    out = json.loads(done.stdout.strip().splitlines()[-1])
    if pinned:
        out["pinned_env"] = PINNED_ENV
    return out


def child(case: str, pinned: bool) -> None:
    import torch

    if pinned:
        torch.backends.mkldnn.enabled = False
        assert torch.backends.cpu.get_cpu_capability() == "DEFAULT", "ATEN_CPU_CAPABILITY did not take"
    print(json.dumps(run_case_here(case)))


def matrix(case: str) -> None:
    """Print the case's digest under each dispatch setting: which settings change what a run computes."""
    pinned = run_case(case)["networks_sha256"]
    print("| setting | networks sha256 | equals pinned |\n|---|---|---|")
    settings = [(name, env, False) for name, env in UNPINNED.items()]
    settings += [(name, env, True) for name, env in UNDER_PINS.items()]
    for name, env, under_pins in settings:
        try:
            out = run_case(case, env, pinned=under_pins)
        except RuntimeError as error:  # e.g. an ATen capability this CPU lacks
            print(f"| {name} | did not run ({str(error).splitlines()[0].split(': ')[-1]}) | - |")
            continue
        print(f"| {name} ({out['cpu_capability']}) | {out['networks_sha256'][:16]} | "
              f"{'yes' if out['networks_sha256'] == pinned else 'no'} |")


def main(cases: list[str]) -> None:
    GOLDEN_DIR.mkdir(exist_ok=True)
    for case in cases or CASES:
        out = run_case(case)
        (GOLDEN_DIR / f"{case}.json").write_text(json.dumps(out, indent=1) + "\n")
        print(case, np.asarray(out["eval_returns"]).mean(axis=1), out["networks_sha256"][:12])


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    if sys.argv[1:2] in (["--child"], ["--child-pinned"]):
        child(sys.argv[2], pinned=sys.argv[1] == "--child-pinned")
    elif sys.argv[1:2] == ["--matrix"]:
        matrix(sys.argv[2] if len(sys.argv) > 2 else "InvertedPendulumBulletEnv-v0__ddpg_per")
    else:
        main(sys.argv[1:])  # no arguments: every case
