"""Training speed, one thread, one process: environment steps per second, ours against Stable-Baselines3.

    pip install -e .[bench]                     # stable-baselines3 (and jax, optax, cpprb)
    python benchmarks/train_speed.py            # 5 turns x 1,000 timed steps per row, ~6 min
    python benchmarks/train_speed.py --quick    # a smoke run

Rows: ``ddpg`` and ``ddpg_per`` on both PyBullet tasks, Hopper with ``compile_update=True`` and with
the progress bar on (training steps with one update each; evaluation excluded), and, when
``stable-baselines3`` is installed, SB3's DDPG with the same settings on Hopper. Each row runs
``--repeats`` times, the rows taking turns, and the table gives each row's median. The update alone,
against a jitted JAX update and its FLOP floor: ``benchmarks/update_speed.py``.
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import torch  # noqa: E402

from ddpg_lib import TrainConfig, train  # noqa: E402

torch.set_num_threads(1)
PENDULUM, HOPPER = "InvertedPendulumBulletEnv-v0", "HopperBulletEnv-v0"
# (label, env_id, algo, compile_update, progress bar)
ROWS = [("Hopper ddpg", HOPPER, "ddpg", False, False), ("Hopper ddpg_per", HOPPER, "ddpg_per", False, False),
        ("Hopper ddpg, compile_update=True", HOPPER, "ddpg", True, False),
        ("Hopper ddpg, progress bar on", HOPPER, "ddpg", False, True),
        ("InvertedPendulum ddpg", PENDULUM, "ddpg", False, False),
        ("InvertedPendulum ddpg_per", PENDULUM, "ddpg_per", False, False)]


def ours_steps_per_second(env_id: str, algo: str, steps: int, compile_update: bool = False,
                          progress: bool = False) -> float:
    """Training steps per second with one update per step, evaluation excluded (the run's own log).

    The first ``log_every`` interval (200 steps, the compilation with ``compile_update``) is left out."""
    config = TrainConfig(env_id=env_id, algo=algo, total_steps=steps + 200, warmup_steps=0, learning_starts=64,
                         eval_every=steps + 200, eval_episodes=1, log_every=200, checkpoint_every=0, device="cpu",
                         compile_update=compile_update)
    run = train(config, progress=progress)
    rates = np.asarray(run.log["steps_per_second"][1:])
    return float(len(rates) / np.sum(1.0 / rates))  # steps / total seconds over the timed intervals


def sb3_steps_per_second(env_id: str, steps: int) -> float | None:
    try:
        from stable_baselines3 import DDPG as SB3DDPG
        from stable_baselines3.common.noise import NormalActionNoise
    except ImportError:
        return None
    from ddpg_lib import make_env

    env = make_env(env_id, seed=0)
    act_dim = env.action_space.shape[0]
    model = SB3DDPG("MlpPolicy", env, learning_rate=1e-3, buffer_size=1_000_000, learning_starts=64,
                    batch_size=64, tau=1e-3, gamma=0.99, train_freq=1, gradient_steps=1,
                    action_noise=NormalActionNoise(np.zeros(act_dim), 0.1 * np.ones(act_dim)),
                    policy_kwargs=dict(net_arch=[400, 300]), device="cpu", seed=0, verbose=0)
    model.learn(200)  # warm-up
    t0 = time.perf_counter()
    model.learn(steps, reset_num_timesteps=False)
    return steps / (time.perf_counter() - t0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--steps", type=int, default=1_000)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    steps, repeats = (400, 1) if args.quick else (args.steps, args.repeats)

    train(TrainConfig(total_steps=200, warmup_steps=0, eval_every=200, eval_episodes=1), progress=False)  # warm-up
    rates: dict[str, list[float]] = {label: [] for label, *_ in ROWS}
    rates["Hopper stable-baselines3 DDPG"] = []
    for _ in range(repeats):
        for label, env_id, algo, compile_update, progress in ROWS:
            rates[label].append(ours_steps_per_second(env_id, algo, steps, compile_update, progress))
        sb3 = sb3_steps_per_second(HOPPER, steps)
        if sb3 is not None:
            rates["Hopper stable-baselines3 DDPG"].append(sb3)
    median = {label: float(np.median(r)) for label, r in rates.items() if r}
    sb3 = median.get("Hopper stable-baselines3 DDPG")

    print(f"one thread; {steps} timed training steps per row (one update each, evaluation excluded), "
          f"median of {repeats} turns; torch {torch.__version__}\n")
    print("| run | steps/s | vs SB3 DDPG (Hopper) | each turn |")
    print("|---|---|---|---|")
    for label, sps in median.items():
        vs = f"{sps / sb3:.2f}x" if sb3 and label.startswith("Hopper") else "-"
        print(f"| {label} | {sps:.0f} | {vs} | {' '.join(f'{r:.0f}' for r in rates[label])} |")
    if sb3 is None:
        print("| stable-baselines3 not installed (pip install -e .[bench]) | - | - |")


if __name__ == "__main__":
    main()
