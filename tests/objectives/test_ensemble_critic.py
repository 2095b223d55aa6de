"""What both fused losses inherit: target updates, bf16 autocast, renamed keys (by default the actor's), checked
precision."""

import pytest
import torch

from srtd_torchrl.modules import EnsembleMLP, make_deterministic_actor, make_tanh_gaussian_actor
from srtd_torchrl.objectives import FusedCQLLoss, FusedTD3BCLoss
from tests.objectives.test_fused_td3bc import ACT, CTX, HIDDEN, OBS, batch

LOSSES = {"td3bc": (FusedTD3BCLoss, make_deterministic_actor, {}),
          "cql": (FusedCQLLoss, make_tanh_gaussian_actor, {"num_random": 3})}


def make(name, **kwargs):
    cls, make_actor, extra = LOSSES[name]
    torch.manual_seed(0)
    actor = make_actor(observation_dim=OBS, context_dim=CTX, action_dim=ACT, hidden=HIDDEN)
    critics = EnsembleMLP(members=2, in_features=OBS + CTX + ACT, out_features=1, hidden=HIDDEN)
    return cls(actor_network=actor, qvalue_network=critics, **extra, **kwargs)


EACH = pytest.mark.parametrize("name", sorted(LOSSES))


@EACH
def test_targets_follow_by_polyak_and_hold_still_otherwise(name):
    loss = make(name)
    with torch.no_grad():  # targets apart from the online weights, so the update has work to do
        for p in loss.target_qvalue_network.parameters():
            p.mul_(0.9)
    target = [p.clone() for p in loss.target_qvalue_network.parameters()]
    online = list(loss.qvalue_network.parameters())
    loss.update_targets(0.25)
    for before, now, o in zip(target, loss.target_qvalue_network.parameters(), online, strict=True):
        torch.testing.assert_close(now, before + 0.25 * (o - before))
    frozen = [n for n, p in loss.named_parameters() if p.requires_grad and n.startswith("target_")]
    assert not frozen


@EACH
def test_bf16_losses_stay_close_to_fp32(name):
    loss = make(name)
    data = batch(n=256)
    torch.manual_seed(2)
    fp32 = loss(data)
    loss.precision = "bf16"
    torch.manual_seed(2)
    bf16 = loss(data)
    for key in ("loss_qvalue", "loss_actor"):
        assert bf16[key].dtype == torch.float32
        torch.testing.assert_close(bf16[key], fp32[key], rtol=0.05, atol=0.05)


@EACH
def test_set_keys_reads_renamed_entries(name):
    loss = make(name)
    data = batch().rename_key_("task_context", "ctx").rename_key_(("next", "task_context"), ("next", "ctx"))
    loss.set_keys(task_context="ctx")
    assert "ctx" in loss.in_keys and ("next", "ctx") in loss.in_keys
    assert loss(data)["loss_qvalue"].isfinite()


@EACH
def test_unknown_precision_is_refused(name):
    with pytest.raises(ValueError, match="precision: got 'fp16'"):
        make(name, precision="fp16")


def test_the_state_keys_default_to_the_actors_own_in_keys():
    from tensordict.nn import TensorDictModule

    made = make_deterministic_actor(observation_dim=OBS, context_dim=CTX, action_dim=ACT, hidden=HIDDEN)
    actor = TensorDictModule(made.module, in_keys=["obs", "ctx"], out_keys=["action"])  # a user's actor's keys
    critics = EnsembleMLP(members=2, in_features=OBS + CTX + ACT, out_features=1, hidden=HIDDEN)
    loss = FusedTD3BCLoss(actor_network=actor, qvalue_network=critics)
    assert loss.in_keys[:2] == ["obs", "ctx"] and ("next", "obs") in loss.in_keys
    data = batch()
    for old, new in (("observation", "obs"), ("task_context", "ctx")):
        data.rename_key_(old, new).rename_key_(("next", old), ("next", new))
    assert loss(data)["loss_qvalue"].isfinite() and loss(data)["loss_actor"].isfinite()
    assert make("cql").in_keys[:2] == ["observation", "task_context"]  # the shipped actors' keys


def test_an_actor_without_two_state_keys_is_refused():
    critics = EnsembleMLP(members=2, in_features=OBS + CTX + ACT, out_features=1, hidden=HIDDEN)
    with pytest.raises(ValueError, match=r"actor_network.in_keys: got \[\], expected the state's two keys"):
        FusedTD3BCLoss(actor_network=torch.nn.Linear(3, 2), qvalue_network=critics)
