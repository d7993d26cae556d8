"""The benchmarks' peers compute what they are compared with: the JAX update is our update."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from test_agent import make_agent, make_batch

pytest.importorskip("jax")
pytest.importorskip("optax")
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

from jax_peer import JaxPeer, params_from_torch  # noqa: E402


def test_the_jax_peer_does_our_update():
    """Started from the same networks and fed the same batches, the JAX update's TD errors and losses
    follow ours over 20 updates (float32 on both sides: to 1e-4 relative)."""
    agent = make_agent()
    peer = JaxPeer(15, 3, params=params_from_torch(agent.actor, agent.critic))
    rng = np.random.default_rng(0)
    for _ in range(20):
        batch = make_batch(rng)
        ours = agent.update(batch)
        td, critic_loss, actor_loss, mean_q = peer.update(batch.obs, batch.action, batch.reward, batch.next_obs,
                                                          batch.terminated)
        np.testing.assert_allclose(td, ours.td_errors, rtol=1e-4, atol=1e-5)
        assert critic_loss == pytest.approx(ours.critic_loss, rel=1e-4)
        assert actor_loss == pytest.approx(ours.actor_loss, rel=1e-4, abs=1e-6)
        assert mean_q == pytest.approx(ours.mean_q, rel=1e-4, abs=1e-6)
