"""Training speed, one thread, one process: environment steps per second and one update vs its FLOP floor.

    python benchmarks/train_speed.py            # 3,000 timed steps per row
    python benchmarks/train_speed.py --quick    # a smoke run

Rows: ``ddpg`` and ``ddpg_per`` on both PyBullet tasks (training steps with one update each;
evaluation excluded), and, when ``stable-baselines3`` is installed (a benchmark-only extra), SB3's
DDPG with the same settings on Hopper. Then the time of one ``DDPG.update`` at Hopper's sizes
against its FLOP floor: the FLOPs of one update divided by this machine's fp32 matmul rate at the
(64 x 400) . (400 x 300) shape, measured here in the same process.
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import torch  # noqa: E402

from ddpg_lib import DDPG, PrioritizedReplayBuffer, TrainConfig, train  # noqa: E402

torch.set_num_threads(1)
ENVS = ("InvertedPendulumBulletEnv-v0", "HopperBulletEnv-v0")


def linear_flops(batch: int, n_in: int, n_out: int, forward: bool = True, weight_grad: bool = False,
                 input_grad: bool = False) -> int:
    """2 * batch * n_in * n_out multiply-adds for each of: forward, weight gradient, input gradient."""
    return 2 * batch * n_in * n_out * (int(forward) + int(weight_grad) + int(input_grad))


def update_flops(obs: int, act: int, batch: int = 64, h1: int = 400, h2: int = 300) -> int:
    """Matmul FLOPs of one DDPG update (elementwise work, a few percent, is left out).

    target: actor' and critic' forward; critic step: critic forward, weight gradients of all three
    layers and input gradients down to the first hidden layer; actor step: actor and critic forward,
    critic input gradients down to the action only (through W_a), actor weight and input gradients.
    """
    actor_fwd = linear_flops(batch, obs, h1) + linear_flops(batch, h1, h2) + linear_flops(batch, h2, act)
    critic_fwd = (linear_flops(batch, obs, h1) + linear_flops(batch, h1 + act, h2)
                  + linear_flops(batch, h2, 1))
    target = actor_fwd + critic_fwd
    critic_step = (critic_fwd + linear_flops(batch, obs, h1, False, True)
                   + linear_flops(batch, h1 + act, h2, False, True, True)
                   + linear_flops(batch, h2, 1, False, True, True))
    actor_step = (actor_fwd + critic_fwd
                  + linear_flops(batch, h2, 1, False, False, True) + linear_flops(batch, act, h2, False, False, True)
                  + linear_flops(batch, h2, act, False, True, True) + linear_flops(batch, h1, h2, False, True, True)
                  + linear_flops(batch, obs, h1, False, True))
    return target + critic_step + actor_step


def matmul_gflops(repeats: int) -> float:
    """fp32 GFLOP/s of (64 x 400) . (400 x 300) on one thread (median of ``repeats`` timings)."""
    a, b = torch.randn(64, 400), torch.randn(400, 300)
    for _ in range(200):
        a @ b
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        a @ b
        times.append(time.perf_counter() - t0)
    return 2 * 64 * 400 * 300 / float(np.median(times)) / 1e9


def update_ms(repeats: int) -> float:
    """Median ms of one update at Hopper's sizes, after a warm-up (the priority update is not timed)."""
    torch.manual_seed(0)
    agent = DDPG(15, 3, -np.ones(3), np.ones(3), TrainConfig(device="cpu"))
    buf = PrioritizedReplayBuffer(100_000, 15, 3, seed=0)
    rng = np.random.default_rng(0)
    for _ in range(10_000):
        buf.add(rng.standard_normal(15), rng.uniform(-1, 1, 3), rng.standard_normal(), rng.standard_normal(15),
                rng.random() < 0.01)
    times = []
    for k in range(2_000 + repeats):  # 2,000 warm-up updates: past the point where denormals used to bite
        batch = buf.sample(64, beta=0.4)
        t0 = time.perf_counter()
        td = agent.update(batch).td_errors
        if k >= 2_000:
            times.append(time.perf_counter() - t0)
        buf.update_priorities(batch.indices, td)
    return float(np.median(times) * 1e3)


def ours_steps_per_second(env_id: str, algo: str, steps: int) -> float:
    """Training steps per second with one update per step, evaluation excluded (the run's own log)."""
    config = TrainConfig(env_id=env_id, algo=algo, total_steps=steps, warmup_steps=0, eval_every=steps,
                         eval_episodes=1, log_every=steps, checkpoint_every=0, device="cpu")
    run = train(config, progress=False)
    return float(run.log["steps_per_second"][-1])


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
    parser.add_argument("--steps", type=int, default=3_000)
    args = parser.parse_args()
    steps = 300 if args.quick else args.steps

    train(TrainConfig(total_steps=200, warmup_steps=0, eval_every=200, eval_episodes=1), progress=False)  # warm-up
    rows = {(env_id, algo): ours_steps_per_second(env_id, algo, steps) for env_id in ENVS
            for algo in ("ddpg", "ddpg_per")}
    sb3 = sb3_steps_per_second("HopperBulletEnv-v0", steps)

    print(f"one thread; {steps} timed training steps per row (one update each, evaluation excluded)\n")
    print("| run | steps/s | vs SB3 DDPG (Hopper) | PER time per step / uniform |")
    print("|---|---|---|---|")
    for (env_id, algo), sps in rows.items():
        vs = f"{sps / sb3:.2f}x" if sb3 and env_id.startswith("Hopper") else "-"
        per = f"{rows[(env_id, 'ddpg')] / sps:.3f}" if algo == "ddpg_per" else "-"
        print(f"| {env_id} {algo} | {sps:.0f} | {vs} | {per} |")
    if sb3:
        print(f"| HopperBulletEnv-v0 stable-baselines3 DDPG | {sb3:.0f} | 1.00x | - |")
    else:
        print("| stable-baselines3 not installed | - | - | - |")

    gflops = matmul_gflops(2_000 if not args.quick else 200)
    flops = update_flops(15, 3)
    floor_ms = flops / (gflops * 1e9) * 1e3
    measured = update_ms(300 if args.quick else 2_000)
    print("\n| one update at Hopper sizes | value |")
    print("|---|---|")
    print(f"| FLOPs (matmuls) | {flops / 1e6:.1f} MFLOP |")
    print(f"| fp32 matmul rate, (64x400).(400x300), one thread | {gflops:.1f} GFLOP/s |")
    print(f"| FLOP floor | {floor_ms:.2f} ms |")
    print(f"| measured update (median) | {measured:.2f} ms |")
    print(f"| measured / floor | {measured / floor_ms:.2f}x |")


if __name__ == "__main__":
    main()
