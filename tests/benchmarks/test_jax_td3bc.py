"""The JAX reference computes the fused step's TD3+BC losses and joins throughput.py's rounds."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from tensordict import TensorDict

from srtd_torchrl.modules import EnsembleMLP, make_deterministic_actor
from srtd_torchrl.objectives import FusedTD3BCLoss

ROOT = Path(__file__).resolve().parents[2]
THROUGHPUT = ROOT / "benchmarks" / "throughput.py"


def jax_reference():
    pytest.importorskip("jax")
    pytest.importorskip("optax")
    sys.path.insert(0, str(ROOT / "benchmarks"))
    import jax_td3bc

    return jax_td3bc


def test_the_jax_losses_are_the_fused_td3bc_losses_on_the_same_weights():
    reference = jax_reference()
    import jax.numpy as jnp

    torch.manual_seed(0)
    obs, ctx, act, n = 5, 3, 2, 64
    actor = make_deterministic_actor(observation_dim=obs, context_dim=ctx, action_dim=act, hidden=(16, 16))
    critics = EnsembleMLP(members=2, in_features=obs + ctx + act, out_features=1, hidden=(16, 16))
    loss = FusedTD3BCLoss(actor, critics, policy_noise=0.0, alpha=2.5, gamma=0.9)
    td = TensorDict({"observation": torch.randn(n, obs), "task_context": torch.eye(ctx)[torch.arange(n) % ctx],
                     "action": torch.rand(n, act) * 2 - 1,
                     "next": {"observation": torch.randn(n, obs), "task_context": torch.eye(ctx)[torch.arange(n) % ctx],
                              "reward": torch.randn(n, 1), "terminated": torch.rand(n, 1) < 0.2}}, [n])

    def array(t):
        return jnp.asarray(t.detach().numpy())

    linears = [m for m in actor.modules() if isinstance(m, torch.nn.Linear)]
    jax_actor = [(array(m.weight.T), array(m.bias)) for m in linears]
    jax_critics = [(array(w), array(b.squeeze(1))) for w, b in zip(critics.weights, critics.biases, strict=True)]
    batch = {"observation": array(torch.cat([td["observation"], td["task_context"]], -1)), "action": array(td["action"]),
             "next_observation": array(torch.cat([td["next", "observation"], td["next", "task_context"]], -1)),
             "reward": array(td["next", "reward"]), "not_done": array((~td["next", "terminated"]).float())}

    critic = reference.critic_loss(jax_critics, jax_actor, jax_critics, batch, jnp.zeros((n, act)), gamma=0.9)
    actor_value = reference.actor_loss(jax_actor, jax_critics, batch, alpha=2.5)
    np.testing.assert_allclose(float(critic), loss.qvalue_loss(td)[0].item(), rtol=1e-5)
    np.testing.assert_allclose(float(actor_value), loss.actor_loss(td)[0].item(), rtol=1e-5)


def test_throughput_times_the_jax_row_in_its_rounds(tmp_path):
    jax_reference()
    done = subprocess.run(
        [sys.executable, str(THROUGHPUT), "--methods", "td3bc", "td3bc_torchrl", "--jax-python", sys.executable,
         "--rounds", "2", "--seconds", "0.05", "--warmup", "0", "--batch", "32", "--peak-seconds", "0.1",
         "--output-dir", str(tmp_path)], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    assert "against jax_td3bc (the authors' stack, same rounds): td3bc " in done.stdout
    (result,) = tmp_path.glob("throughput-*.json")
    rows = {r["method"]: r for r in json.loads(result.read_text())["rows"]}
    assert list(rows) == ["td3bc", "td3bc_torchrl", "jax_td3bc"]
    jax_row = rows["jax_td3bc"]
    assert jax_row["batch"] == 32 and len(jax_row["rounds"]) == 2 and jax_row["gflop_per_update"] > 0
    assert rows["td3bc"]["vs_jax"] == rows["td3bc"]["updates_per_s"] / jax_row["updates_per_s"]
    assert jax_row["baseline"] == "td3bc_torchrl"
    assert json.loads(result.read_text())["matmul_gflops"]["fp32_layer_xla"] > 0


def test_an_interpreter_that_is_not_there_is_refused_before_any_row_starts(tmp_path):
    done = subprocess.run([sys.executable, str(THROUGHPUT), "--jax-python", str(tmp_path / "no-python"),
                           "--output-dir", str(tmp_path)], capture_output=True, text=True, timeout=120)
    assert done.returncode == 2 and "--jax-python: got " in done.stderr and "expected an executable" in done.stderr
    assert not list(tmp_path.glob("throughput-*"))
