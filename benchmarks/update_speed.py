"""One DDPG update at Hopper's sizes, ours against a jitted JAX + optax update, on one thread of one core.

    pip install -e .[bench]                      # jax, optax (and cpprb, stable-baselines3)
    python benchmarks/update_speed.py            # ~3 min, most of it compiling
    python benchmarks/update_speed.py --quick    # a smoke run
    python benchmarks/update_speed.py --tried    # also the variants tried and not kept (~3 more min)

Every row does the same update (batch 64, 400-300 networks, 15 observations, 3 actions: target,
critic step, actor step, soft updates) on the same numpy batches and returns numpy TD errors and
Python floats. The rows run interleaved, 50 updates each in turn, in one process, so that a slower
or busier moment of the machine hits all of them alike; the table gives each row's median and its
ratio to the JAX peer (``benchmarks/jax_peer.py``). The FLOP floor is the matmul work of one update
divided by this machine's fp32 matmul rate at the (64 x 400) . (400 x 300) shape, measured here.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from collections.abc import Callable

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import torch  # noqa: E402

from ddpg_lib import DDPG, Batch, ReplayBuffer, TrainConfig  # noqa: E402
from ddpg_lib.core.compiled import CompiledUpdate  # noqa: E402
from ddpg_lib.core.reference import textbook_update  # noqa: E402

torch.set_num_threads(1)
OBS, ACT, BATCH = 15, 3, 64
Update = Callable[[Batch], object]


def linear_flops(batch: int, n_in: int, n_out: int, forward: bool = True, weight_grad: bool = False,
                 input_grad: bool = False) -> int:
    """2 * batch * n_in * n_out multiply-adds for each of: forward, weight gradient, input gradient."""
    return 2 * batch * n_in * n_out * (int(forward) + int(weight_grad) + int(input_grad))


def update_flops(obs: int = OBS, act: int = ACT, batch: int = BATCH, h1: int = 400, h2: int = 300) -> int:
    """Matmul FLOPs of one DDPG update (element-wise work, a few percent, is left out).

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


def matmul_gflops(repeats: int, device: str = "cpu") -> float:
    """fp32 GFLOP/s of (64 x 400) . (400 x 300) (median of ``repeats`` timings)."""
    a, b = torch.randn(BATCH, 400, device=device), torch.randn(400, 300, device=device)
    for _ in range(200):
        a @ b
    times = []
    for _ in range(repeats):
        _sync(device)
        t0 = time.perf_counter()
        a @ b
        _sync(device)
        times.append(time.perf_counter() - t0)
    return 2 * BATCH * 400 * 300 / float(np.median(times)) / 1e9


def _sync(device: str) -> None:
    if device == "cuda":
        torch.cuda.synchronize()


def batches(count: int) -> list[Batch]:
    """``count`` uniform batches from a buffer of 10,000 random Hopper-sized transitions."""
    rng = np.random.default_rng(0)
    buf = ReplayBuffer(10_000, OBS, ACT, seed=0)
    for _ in range(10_000):
        buf.add(rng.standard_normal(OBS), rng.uniform(-1, 1, ACT), rng.standard_normal(), rng.standard_normal(OBS),
                rng.random() < 0.01)
    return [buf.sample(BATCH) for _ in range(count)]


def agent(device: str = "cpu", **config: object) -> DDPG:
    torch.manual_seed(0)
    return DDPG(OBS, ACT, -np.ones(ACT), np.ones(ACT), TrainConfig(device=device, **config).agent_config())


def jax_update() -> Update | None:
    """The JAX peer's update, or None where jax and optax are not installed."""
    try:
        from jax_peer import JaxPeer
    except ImportError:
        return None
    peer = JaxPeer(OBS, ACT)
    return lambda b: peer.update(b.obs, b.action, b.reward, b.next_obs, b.terminated)


def previous_default_update() -> Update:
    """``DDPG.update`` as it was before ``FusedAdamStep``: the critic steps by ``backward()`` and
    ``Adam.step()``, the actor by its own gradients and ``Adam.step()`` (same values, bit for bit)."""
    from ddpg_lib.core.speedups import flush_denormals

    old = agent()
    actor_params = list(old.actor.parameters())

    def update(b: Batch) -> object:
        with flush_denormals():
            obs, action, reward, next_obs, terminated, weights = old.batch_tensors(b)
            with torch.no_grad():
                next_q = old.critic_target(next_obs, old.actor_target(next_obs))
                y = reward + old.config.gamma * (1.0 - terminated) * next_q
            q = old.critic(obs, action)
            td_error = y - q
            critic_loss = old.critic_loss(td_error, weights)
            old.critic_opt.zero_grad(set_to_none=True)
            critic_loss.backward()
            old.critic_opt.step()
            actor_loss = -old.critic(obs, old.actor(obs)).mean()
            for param, grad in zip(actor_params, torch.autograd.grad(actor_loss, actor_params)):
                param.grad = grad
            old.actor_opt.step()
            old.update_targets()
            return td_error.detach().squeeze(1).numpy(), critic_loss.item(), actor_loss.item(), q.mean().item()

    return update


def compiled_textbook_update(mode: str | None) -> Update:
    """``torch.compile`` of the whole textbook update, both optimiser steps included (graph breaks at
    ``backward()`` and ``step()``, so Dynamo runs it as several graphs with eager code between)."""
    plain = agent()
    return torch.compile(lambda b: textbook_update(plain, b), mode=mode)


def compile_update_through_dynamo(data: list[Batch], **options: object) -> Update:
    """``compile_update``'s two passes through ``torch.compile(fullgraph=True)`` (TorchDynamo captures
    the graph and checks its guards on every call) instead of ``make_fx`` once."""
    import ddpg_lib.core.compiled

    compiled = CompiledUpdate(agent())
    library_compile_pass = ddpg_lib.core.compiled.compile_pass
    ddpg_lib.core.compiled.compile_pass = lambda fn, example: torch.compile(fn, fullgraph=True, options=options)
    try:
        compiled(data[0])  # builds (and compiles) the passes
    finally:
        ddpg_lib.core.compiled.compile_pass = library_compile_pass
    return compiled


def rows(device: str, tried: bool, data: list[Batch]) -> dict[str, Update]:
    ours, compiled = agent(device), CompiledUpdate(agent(device))
    plain = agent(device)
    table: dict[str, Update] = {
        "ours: DDPG.update (default)": ours.update,
        "ours: compile_update=True": compiled,
        "plain PyTorch: textbook_update": lambda b: textbook_update(plain, b),
    }
    if tried and device == "cpu":
        table["before: DDPG.update with Adam.step()"] = previous_default_update()
        table["tried: torch.compile(textbook_update)"] = compiled_textbook_update(None)
        table["tried: the same, max-autotune-no-cudagraphs"] = compiled_textbook_update("max-autotune-no-cudagraphs")
        table["tried: compile_update's passes via torch.compile"] = compile_update_through_dynamo(data)
        table["tried: the same, cpp_wrapper"] = compile_update_through_dynamo(data, cpp_wrapper=True)
    peer = jax_update()
    if peer is not None:
        table["JAX + optax, one jitted update"] = peer
    return table


def jax_versions() -> str:
    try:
        import jax
        import optax
    except ImportError:
        return ""
    return f"; jax {jax.__version__}, optax {optax.__version__}"


def time_rows(table: dict[str, Update], data: list[Batch], rounds: int, device: str) -> dict[str, float]:
    """Median seconds per update of each row, the rows interleaved ``len(data)`` updates at a time."""
    for name, update in table.items():  # compile / jit / warm up: past the first few hundred updates
        started = time.perf_counter()
        for b in data * 4:
            update(b)
        print(f"  warm-up {name}: {time.perf_counter() - started:.1f} s", file=sys.stderr)
    times: dict[str, list[float]] = {name: [] for name in table}
    for _ in range(rounds):
        for name, update in table.items():
            for b in data:
                t0 = time.perf_counter()
                update(b)
                _sync(device)
                times[name].append(time.perf_counter() - t0)
    return {name: float(np.median(t)) for name, t in times.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="few rounds: a smoke run")
    parser.add_argument("--tried", action="store_true", help="also time the variants tried and not kept")
    parser.add_argument("--device", default="cpu", choices=("cpu", "cuda"), help="where our rows run")
    args = parser.parse_args()
    rounds = 3 if args.quick else 40

    data = batches(50)
    medians = time_rows(rows(args.device, args.tried, data), data, rounds, args.device)
    floor_ms = update_flops() / (matmul_gflops(200 if args.quick else 2_000, args.device) * 1e9) * 1e3
    jax_ms = medians.get("JAX + optax, one jitted update")
    print(f"one update, batch {BATCH}, 400-300 networks, {OBS} obs / {ACT} actions; {args.device}, one thread; "
          f"{platform.processor() or platform.machine()}; torch {torch.__version__}{jax_versions()}; "
          f"median of {rounds * 50} interleaved updates per row\n")
    print("| update | ms | vs JAX | vs FLOP floor |")
    print("|---|---|---|---|")
    for name, seconds in medians.items():
        ms = seconds * 1e3
        vs_jax = f"{ms / (jax_ms * 1e3):.2f}x" if jax_ms else "-"
        print(f"| {name} | {ms:.2f} | {vs_jax} | {ms / floor_ms:.2f}x |")
    if jax_ms is None:
        print("| JAX peer: jax and optax not installed (pip install -e .[bench]) | - | - | - |")
    print(f"\nFLOP floor: {update_flops() / 1e6:.1f} MFLOP of matmuls at the measured (64x400).(400x300) rate "
          f"= {floor_ms:.2f} ms")


if __name__ == "__main__":
    main()
