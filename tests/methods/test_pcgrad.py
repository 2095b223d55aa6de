from functools import partial

import pytest
import torch
from torchrl.objectives import TD3BCLoss

from srtd_torchrl.methods import FusedPCGradTD3BC, PCGradTD3BC
from srtd_torchrl.methods.pcgrad import per_task_gradients, project_conflicting, split_by_task
from srtd_torchrl.objectives import FusedTD3BCLoss, PerSampleTD3BCLoss
from tests.methods.row_blocks import assert_row_blocks_take_pytorch_s_steps
from tests.methods.test_td3bc import make_batch

GEN = torch.Generator


def test_known_projection_of_two_conflicting_gradients():
    g = torch.tensor([[1.0, 0.0], [-1.0, 1.0]])
    # g1 - (g1.g2 / |g2|^2) g2 = [0.5, 0.5];  g2 - (g2.g1 / |g1|^2) g1 = [0, 1]
    torch.testing.assert_close(project_conflicting(g, generator=GEN().manual_seed(0)), torch.tensor([0.5, 1.5]))


def test_agreeing_gradients_are_summed_unchanged():
    g = torch.tensor([[1.0, 2.0, 0.0], [0.5, 0.1, 3.0], [2.0, 0.0, 1.0]])
    torch.testing.assert_close(project_conflicting(g, generator=GEN().manual_seed(0)), g.sum(0))


def test_no_projected_gradient_conflicts_with_an_original_one_it_was_projected_on():
    g = torch.randn(6, 20, generator=GEN().manual_seed(1))
    projected = g.clone()
    gen = GEN().manual_seed(2)
    for i in range(len(g)):  # the same loop, checking after each projection
        for j in torch.randperm(len(g), generator=gen).tolist():
            if j != i and projected[i] @ g[j] < 0:
                projected[i] -= (projected[i] @ g[j]) / g[j].pow(2).sum() * g[j]
                assert abs(float(projected[i] @ g[j])) < 1e-4
    torch.testing.assert_close(project_conflicting(g, generator=GEN().manual_seed(2)), projected.sum(0))


METHODS = {FusedPCGradTD3BC: partial(FusedTD3BCLoss, reduction="none"),
           PCGradTD3BC: partial(PerSampleTD3BCLoss, bounds=(-1.0, 1.0), reduction="none")}


def _method(mode, cls=PCGradTD3BC, **kwargs):
    torch.manual_seed(0)
    return cls(observation_dim=3, context_dim=2, action_dim=2, hidden=(16, 16), gradient_mode=mode, **kwargs)


@pytest.mark.parametrize("mode", ["split", "loop"])
def test_fused_pcgrad_in_row_blocks_takes_pytorch_s_steps(mode, monkeypatch):
    batch = make_batch(n=1200)  # two tasks of 600 rows: blocks on one thread in every task's backward
    batch["task_id"] = torch.arange(1200) % 2
    assert_row_blocks_take_pytorch_s_steps(partial(_method, mode, FusedPCGradTD3BC), batch, monkeypatch)


def test_batched_fused_pcgrad_runs_its_networks_on_pytorch_s_kernels():
    method = _method("batched", FusedPCGradTD3BC, row_blocks=True)  # its one vmapped backward cannot run numpy
    assert not method.loss_module.qvalue_network.row_blocks and not method.actor.module.body.row_blocks
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        batch = make_batch(n=1200)
        batch["task_id"] = torch.arange(1200) % 2
        assert torch.isfinite(method.update(batch)["loss_qvalue"])
    finally:
        torch.set_num_threads(before)


def test_split_by_task_keeps_every_row_once_grouped_by_task():
    batch = make_batch(n=10)
    batch["task_id"] = torch.tensor([2, 0, 2, 2, 0, 4, 2, 0, 4, 2])
    batch["row"] = torch.arange(10)
    parts = split_by_task(batch, batch["task_id"])
    assert [p["task_id"].unique().tolist() for p in parts] == [[0], [2], [4]]
    assert [p["row"].tolist() for p in parts] == [[1, 4, 7], [0, 2, 3, 6, 9], [5, 8]]


@pytest.mark.parametrize("cls", list(METHODS), ids=lambda c: c.__name__)
def test_split_mode_takes_the_same_steps_as_whole_batch_gradients(cls):
    """Without smoothing noise (the one random draw split mode takes per task), both modes agree."""
    batch = make_batch()
    batch["task_id"] = torch.tensor([0] * 30 + [1] * 9 + [2] * 25)[torch.randperm(64, generator=GEN().manual_seed(3))]
    noiseless = partial(METHODS[cls], policy_noise=0.0)
    methods = [_method(mode, cls, loss=noiseless) for mode in ("split", "batched")]
    logs = [[m.update(batch) for _ in range(4)] for m in methods]
    for key in ("loss_qvalue", "loss_actor"):
        torch.testing.assert_close(logs[0][-1][key], logs[1][-1][key])
    split, batched = (m.loss_module for m in methods)
    for a, b in zip(split.parameters(), batched.parameters(), strict=True):
        torch.testing.assert_close(a, b)
    untrained = _method("split", cls).loss_module
    assert not torch.allclose(next(split.parameters()), next(untrained.parameters()))


def test_fused_and_torchrl_pcgrad_differ_only_in_the_step_they_run_on():
    batch = make_batch()
    batch["task_id"] = torch.arange(64) % 4
    fused, torchrl = _method("split", FusedPCGradTD3BC), _method("split", PCGradTD3BC)
    assert fused.loss_module.reduction == torchrl.loss_module.reduction == "none"
    assert [p.shape for p in fused.pcgrad["actor"].params] == [p.shape for p in torchrl.pcgrad["actor"].params]
    critic_sizes = [sum(p.numel() for p in m.pcgrad["critic"].params) for m in (fused, torchrl)]
    assert critic_sizes[0] == critic_sizes[1]  # both twin critics, fused or stacked
    for method in (fused, torchrl):
        assert torch.isfinite(torch.stack(list(method.update(batch).values()))).all()


def test_batched_task_gradients_equal_one_backward_per_task():
    batch = make_batch()
    batch["task_id"] = torch.arange(64) % 3
    method = _method("batched")
    params = list(method.loss_module.qvalue_network_params.values(True, True))
    grads = []
    for mode in ("batched", "loop"):
        torch.manual_seed(7)
        loss, _ = method.loss_module.qvalue_loss(batch)
        grads.append(per_task_gradients(loss, batch["task_id"], params, mode=mode))
    assert grads[0].shape[0] == 3
    torch.testing.assert_close(grads[0], grads[1])


@pytest.mark.parametrize("cls", list(METHODS), ids=lambda c: c.__name__)
def test_pcgrad_td3bc_trains_in_every_mode(cls):
    batch = make_batch()
    batch["task_id"] = torch.arange(64) % 2
    for mode in ("split", "batched", "loop"):
        method = _method(mode, cls)
        losses = [method.update(batch) for _ in range(4)]
        assert "loss_actor" in losses[1].keys() and all(torch.isfinite(v) for v in losses[-1].values())


def test_fused_pcgrad_runs_under_bf16_autocast():
    batch = make_batch()
    batch["task_id"] = torch.arange(64) % 3
    method = _method("split", FusedPCGradTD3BC, precision="bf16")
    before = [p.detach().clone() for p in method.loss_module.actor_network.parameters()]
    losses = [method.update(batch) for _ in range(2)]
    assert all(torch.isfinite(v) for v in losses[-1].values())
    assert all(not torch.equal(a, p) for a, p in zip(before, method.loss_module.actor_network.parameters(), strict=True))


def test_pcgrad_refuses_reduced_losses_split_without_actor_terms_and_compile():
    sizes = dict(observation_dim=3, context_dim=2, action_dim=2, hidden=(8,))
    with pytest.raises(ValueError, match="reduction='none'"):
        PCGradTD3BC(**sizes, loss=partial(TD3BCLoss, bounds=(-1.0, 1.0), reduction="mean"))
    with pytest.raises(ValueError, match="reduction='none'"):
        FusedPCGradTD3BC(**sizes, loss=FusedTD3BCLoss)
    with pytest.raises(ValueError, match="actor_terms .*TD3BCLoss has none"):
        PCGradTD3BC(**sizes, loss=partial(TD3BCLoss, bounds=(-1.0, 1.0), reduction="none"))
    with pytest.raises(ValueError, match="gradient_mode: got .vmap., expected one of .split., .batched., .loop."):
        FusedPCGradTD3BC(**sizes, gradient_mode="vmap")
    with pytest.raises(ValueError, match="compile: PCGrad"):
        FusedPCGradTD3BC(**sizes, compile=True)

