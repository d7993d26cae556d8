"""The DDPG update written in JAX + optax as one jitted function: the peer that ``update_speed.py`` times.

The same update as :meth:`ddpg_lib.core.agent.DDPG.update` in the CleanRL-JAX style, at the same sizes:

1. y = r + gamma (1 - d) Q'(s', mu'(s'))
2. critic step on mean (y - Q(s, a))^2, Adam(1e-3) with L2 decay 1e-2 on the weight matrices only
3. actor step on -mean Q(s, mu(s)) through the updated critic, Adam(1e-4)
4. soft updates theta' <- theta' + tau (theta - theta')

Networks as ``ddpg_lib.core.networks``: actor obs -> 400 -> 300 -> act (ReLU, ReLU, tanh); critic
obs -> 400, then ``W_h h + W_a a + b`` -> 300 -> 1. Plain pytrees of arrays, no neural-network
library. It takes numpy batches and returns numpy TD errors and Python floats, as ours does, so the
two are timed on the same terms. Only for benchmarking: ``pip install -e .[bench]``.
"""

from __future__ import annotations

import os
from typing import Any, NamedTuple

# One thread, as ours: XLA's CPU client otherwise spreads work over every core.
os.environ.setdefault("XLA_FLAGS", "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1")

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
import optax  # noqa: E402

Params = dict[str, Any]


def _dense(key: jax.Array, n_in: int, n_out: int, bound: float) -> dict[str, jax.Array]:
    k_w, k_b = jax.random.split(key)
    return {"w": jax.random.uniform(k_w, (n_in, n_out), minval=-bound, maxval=bound),
            "b": jax.random.uniform(k_b, (n_out,), minval=-bound, maxval=bound)}


def init_params(key: jax.Array, obs_dim: int, act_dim: int, hidden: tuple[int, int] = (400, 300)) -> Params:
    """Actor and critic parameters with the paper's initialisation (fan-in uniform; last layer 3e-3)."""
    h1, h2 = hidden
    keys = jax.random.split(key, 7)
    actor = {"l1": _dense(keys[0], obs_dim, h1, obs_dim ** -0.5), "l2": _dense(keys[1], h1, h2, h1 ** -0.5),
             "out": _dense(keys[2], h2, act_dim, 3e-3)}
    joint_bound = (h1 + act_dim) ** -0.5
    critic = {"l1": _dense(keys[3], obs_dim, h1, obs_dim ** -0.5), "joint": _dense(keys[4], h1, h2, joint_bound),
              "w_action": jax.random.uniform(keys[5], (act_dim, h2), minval=-joint_bound, maxval=joint_bound),
              "out": _dense(keys[6], h2, 1, 3e-3)}
    return {"actor": actor, "critic": critic}


def params_from_torch(actor: Any, critic: Any) -> Params:
    """The parameters of a ``ddpg_lib`` actor and critic, as this module's pytree (weights transposed)."""
    def dense(layer: Any) -> dict[str, jax.Array]:
        return {"w": jnp.asarray(layer.weight.detach().numpy().T), "b": jnp.asarray(layer.bias.detach().numpy())}

    net = actor.net
    return {"actor": {"l1": dense(net[1]), "l2": dense(net[4]), "out": dense(net[7])},
            "critic": {"l1": dense(critic.obs_layer[1]), "joint": dense(critic.joint_obs),
                       "w_action": jnp.asarray(critic.joint_action.weight.detach().numpy().T),
                       "out": dense(critic.out)}}


def actor_apply(p: Params, obs: jax.Array) -> jax.Array:
    h = jax.nn.relu(obs @ p["l1"]["w"] + p["l1"]["b"])
    h = jax.nn.relu(h @ p["l2"]["w"] + p["l2"]["b"])
    return jnp.tanh(h @ p["out"]["w"] + p["out"]["b"])


def critic_apply(p: Params, obs: jax.Array, action: jax.Array) -> jax.Array:
    h = jax.nn.relu(obs @ p["l1"]["w"] + p["l1"]["b"])
    h = jax.nn.relu(h @ p["joint"]["w"] + action @ p["w_action"] + p["joint"]["b"])
    return (h @ p["out"]["w"] + p["out"]["b"])[:, 0]


class PeerState(NamedTuple):
    online: Params
    target: Params
    actor_opt: optax.OptState
    critic_opt: optax.OptState


def _optimisers(actor_lr: float, critic_lr: float, weight_decay: float) -> tuple[Any, Any]:
    weights_only = lambda tree: jax.tree_util.tree_map(lambda x: x.ndim >= 2, tree)  # noqa: E731
    critic = optax.chain(optax.add_decayed_weights(weight_decay, mask=weights_only), optax.adam(critic_lr))
    return optax.adam(actor_lr), critic


def make_update(gamma: float = 0.99, tau: float = 1e-3, actor_lr: float = 1e-4, critic_lr: float = 1e-3,
                weight_decay: float = 1e-2):
    """``(init_state, update)``: ``update(state, obs, action, reward, next_obs, terminated)`` is one jitted
    call returning ``(state, td_errors, critic_loss, actor_loss, mean_q)`` as device arrays."""
    actor_tx, critic_tx = _optimisers(actor_lr, critic_lr, weight_decay)

    def init_state(params: Params) -> PeerState:
        return PeerState(params, jax.tree_util.tree_map(jnp.copy, params),
                         actor_tx.init(params["actor"]), critic_tx.init(params["critic"]))

    def update(state: PeerState, obs, action, reward, next_obs, terminated):
        online, target = state.online, state.target
        y = reward + gamma * (1.0 - terminated) * critic_apply(
            target["critic"], next_obs, actor_apply(target["actor"], next_obs))

        def critic_loss_fn(critic_params):
            q = critic_apply(critic_params, obs, action)
            td = y - q
            return jnp.mean(td ** 2), (td, q)

        (critic_loss, (td, q)), critic_grads = jax.value_and_grad(critic_loss_fn, has_aux=True)(online["critic"])
        critic_updates, critic_opt = critic_tx.update(critic_grads, state.critic_opt, online["critic"])
        critic_params = optax.apply_updates(online["critic"], critic_updates)

        def actor_loss_fn(actor_params):
            return -jnp.mean(critic_apply(critic_params, obs, actor_apply(actor_params, obs)))

        actor_loss, actor_grads = jax.value_and_grad(actor_loss_fn)(online["actor"])
        actor_updates, actor_opt = actor_tx.update(actor_grads, state.actor_opt, online["actor"])
        new_online = {"actor": optax.apply_updates(online["actor"], actor_updates), "critic": critic_params}
        new_target = optax.incremental_update(new_online, target, tau)
        return PeerState(new_online, new_target, actor_opt, critic_opt), td, critic_loss, actor_loss, jnp.mean(q)

    return init_state, jax.jit(update, donate_argnums=0)


class JaxPeer:
    """The jitted update behind the interface the benchmark times: numpy batch in, numpy and floats out."""

    def __init__(self, obs_dim: int, act_dim: int, seed: int = 0, params: Params | None = None) -> None:
        init_state, self._update = make_update()
        if params is None:
            params = init_params(jax.random.PRNGKey(seed), obs_dim, act_dim)
        self.state = init_state(params)

    def update(self, obs: np.ndarray, action: np.ndarray, reward: np.ndarray, next_obs: np.ndarray,
               terminated: np.ndarray) -> tuple[np.ndarray, float, float, float]:
        self.state, td, critic_loss, actor_loss, mean_q = self._update(
            self.state, obs, action, reward, next_obs, terminated)
        return np.asarray(td), float(critic_loss), float(actor_loss), float(mean_q)
