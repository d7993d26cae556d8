"""Golden runs: short training runs whose evaluation returns and final networks are stored in
``tests/golden/``. Code changes that must not alter what a run computes are checked against them
bit for bit (``tests/test_golden.py``).

The files record the torch version that made them: bit-identity is promised for that version (the
pinned CI torch); another torch may round differently, and the test says so instead of a bare mismatch.

Regenerate only in a commit that changes the computation on purpose, and say so in that commit:
``python tests/golden_runs.py [CASE ...]`` (a new case alone: name it).
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import torch

from ddpg_lib import TrainConfig, train
from ddpg_lib.core.config import with_preset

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


def golden_config(case: str) -> TrainConfig:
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


def run_case(case: str) -> dict:
    """Train the case and return what is compared: eval returns, the log's losses, the network digest."""
    agents = []

    def keep_agent(step, agent, buffer):
        if step == SHORT["total_steps"]:
            agents.append(agent)

    run = train(golden_config(case), progress=False, callback=keep_agent)
    return {"torch_version": torch.__version__, "eval_steps": run.eval_steps, "eval_returns": run.eval_returns.tolist(),
            "critic_loss": run.log["critic_loss"], "mean_q": run.log["mean_q"],
            "networks_sha256": network_digest(agents[0])}


def main(cases: list[str]) -> None:
    torch.set_num_threads(1)
    GOLDEN_DIR.mkdir(exist_ok=True)
    for case in cases or CASES:
        out = run_case(case)
        (GOLDEN_DIR / f"{case}.json").write_text(json.dumps(out, indent=1) + "\n")
        print(case, np.asarray(out["eval_returns"]).mean(axis=1), out["networks_sha256"][:12])


if __name__ == "__main__":
    import sys

    main(sys.argv[1:])  # no arguments: every case
