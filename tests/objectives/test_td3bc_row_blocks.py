"""TD3+BC's gradients by hand in row blocks are autograd's on the fused loss, and are used only where they apply."""

import copy
from functools import partial

import pytest
import torch
from tensordict import TensorDict

from srtd_torchrl.methods import FusedTD3BC
from srtd_torchrl.modules import EnsembleMLP, ObservationNormalizer, SoftModularBody, make_deterministic_actor
from srtd_torchrl.modules.row_threads import MIN_BLOCK_ROWS, PART_ROWS, row_block_step
from srtd_torchrl.objectives import FusedTD3BCLoss
from srtd_torchrl.objectives.td3bc_row_blocks import HAND_MIN_BLOCK_ROWS, RowBlockTD3BCGradients

OBS, CTX, ACT, HIDDEN = 5, 3, 2, (32, 32)


@pytest.fixture
def threads():
    """Set the thread count for one test and put it back after."""
    before = torch.get_num_threads()
    yield torch.set_num_threads
    torch.set_num_threads(before)


def batch(n: int, seed: int = 0) -> TensorDict:
    g = torch.Generator().manual_seed(seed)
    ctx = torch.eye(CTX)[torch.arange(n) % CTX]
    return TensorDict({
        "observation": torch.randn(n, OBS, generator=g) * 3 + 1, "task_context": ctx,
        "action": torch.rand(n, ACT, generator=g) * 2 - 1,
        "next": {"observation": torch.randn(n, OBS, generator=g) * 3 + 1, "task_context": ctx,
                 "reward": torch.randn(n, 1, generator=g), "done": torch.arange(n)[:, None] % 7 == 0,
                 "terminated": torch.arange(n)[:, None] % 7 == 0},
    }, [n])


def normalizer(kind: str) -> ObservationNormalizer | None:
    data = batch(300, seed=1)
    if kind == "none":
        return None
    task_id = data["task_context"].argmax(-1)
    return ObservationNormalizer.from_data(data["observation"], task_id=task_id if kind == "per_task" else None,
                                           num_tasks=CTX)


def make_loss(*, norm: str = "none", loss_class=FusedTD3BCLoss, body=None, **kwargs) -> FusedTD3BCLoss:
    torch.manual_seed(0)
    n = normalizer(norm)
    actor = make_deterministic_actor(observation_dim=OBS, context_dim=CTX, action_dim=ACT, hidden=HIDDEN,
                                     normalizer=n, body=body, row_blocks=True)
    critics = EnsembleMLP(members=2, in_features=OBS + CTX + ACT, out_features=1, hidden=HIDDEN, normalizer=n,
                          row_blocks=True)
    loss = loss_class(actor_network=actor, qvalue_network=critics, **kwargs)
    with torch.no_grad():  # targets apart from the online weights, so a mix-up would show
        for p in loss.target_qvalue_network.parameters():
            p.mul_(0.9)
        for p in loss.target_actor_network.parameters():
            p.mul_(1.1)
    return loss


def by_autograd(loss: FusedTD3BCLoss, td: TensorDict, which: str, seed: int):
    loss.zero_grad(set_to_none=True)
    torch.manual_seed(seed)
    with row_block_step():
        value, _ = loss.qvalue_loss(td) if which == "qvalue" else loss.actor_loss(td)
        value.backward()
    return value.detach(), [p.grad for p in loss.parameters() if p.requires_grad]


def by_hand(loss: FusedTD3BCLoss, td: TensorDict, which: str, seed: int):
    loss.zero_grad(set_to_none=True)
    gradients = RowBlockTD3BCGradients(loss)
    assert gradients.applies(td)
    torch.manual_seed(seed)
    with row_block_step():
        value = getattr(gradients, which)(td)
    return value, [p.grad for p in loss.parameters() if p.requires_grad]


def assert_same(hand, reference):
    (value, grads), (expected, expected_grads) = hand, reference
    torch.testing.assert_close(value, expected, rtol=1e-5, atol=1e-6)
    assert [g is None for g in grads] == [g is None for g in expected_grads]  # the same parameters get gradients
    for g, e in zip(grads, expected_grads, strict=True):
        if e is not None:
            torch.testing.assert_close(g, e, rtol=1e-4, atol=1e-5 * e.abs().max().item())


@pytest.mark.parametrize("which", ["qvalue", "actor"])
@pytest.mark.parametrize("norm", ["none", "global", "per_task"])
@pytest.mark.parametrize("count", [1, 2])
def test_losses_and_gradients_are_autograd_s(threads, which, norm, count):
    threads(count)
    loss, td = make_loss(norm=norm), batch(count * HAND_MIN_BLOCK_ROWS + 37)
    reference = by_autograd(loss, td, which, seed=3)
    assert_same(by_hand(loss, td, which, seed=3), reference)
    critic_grads = [p.grad for p in loss.qvalue_network.parameters()]
    assert all(g is None for g in critic_grads) == (which == "actor")  # the actor's step leaves the critics alone


@pytest.mark.parametrize("which", ["qvalue", "actor"])
def test_a_thread_s_rows_in_several_parts_add_up(threads, which):
    threads(1)
    loss, td = make_loss(norm="global"), batch(2 * PART_ROWS + 300)
    assert_same(by_hand(loss, td, which, seed=4), by_autograd(loss, td, which, seed=4))


def test_a_terminal_transition_has_no_bootstrap_and_the_noise_is_the_loss_s(threads):
    threads(1)
    loss, td = make_loss(), batch(MIN_BLOCK_ROWS)
    td["next", "terminated"][:] = True
    with torch.no_grad():
        loss.target_qvalue_network.biases[-1].fill_(1e3)  # any bootstrapped value would dominate the loss
    assert_same(by_hand(loss, td, "qvalue", seed=5), by_autograd(loss, td, "qvalue", seed=5))
    td["next", "terminated"][:] = False
    hand, _ = by_hand(loss, td, "qvalue", seed=5)
    assert hand > 1e5  # now it does
    assert_same(by_hand(loss, td, "qvalue", seed=6), by_autograd(loss, td, "qvalue", seed=6))
    other, _ = by_hand(loss, td, "qvalue", seed=7)
    assert other != by_hand(loss, td, "qvalue", seed=6)[0]  # the smoothing noise comes from torch's generator


def test_it_reads_the_parameters_where_they_are_now(threads):
    threads(1)
    loss, td = make_loss(), batch(MIN_BLOCK_ROWS)
    gradients = RowBlockTD3BCGradients(loss)
    gradients.qvalue(td)
    loss.double().float()  # every parameter's data moves to new memory
    with torch.no_grad():
        loss.qvalue_network.weights[1].mul_(2.0)
    loss.zero_grad(set_to_none=True)
    torch.manual_seed(8)
    with row_block_step():
        hand = gradients.qvalue(td), [p.grad for p in loss.parameters() if p.requires_grad]
    assert_same(hand, by_autograd(loss, td, "qvalue", seed=8))


class ScaledBC(FusedTD3BCLoss):
    """A custom loss: the by-hand gradients would not know its math."""


@pytest.mark.parametrize("case", ["subclass", "per-sample", "bf16", "small batch", "float64", "1-D reward",
                                  "soft modularization", "autocast"])
def test_it_does_not_apply_where_the_math_or_the_batch_is_not_its_own(threads, case):
    threads(1)
    td = batch(MIN_BLOCK_ROWS)
    kwargs = {"subclass": dict(loss_class=ScaledBC), "per-sample": dict(reduction="none"),
              "bf16": dict(precision="bf16"),
              "soft modularization": dict(body=partial(SoftModularBody, hidden=16, modules=2, representation=16,
                                                       layers=2))}.get(case, {})
    if case == "soft modularization":
        torch.manual_seed(0)
        actor = make_deterministic_actor(observation_dim=OBS, context_dim=CTX, action_dim=ACT, **kwargs)
        loss = FusedTD3BCLoss(actor, EnsembleMLP(members=2, in_features=OBS + CTX + ACT, out_features=1,
                                                 hidden=HIDDEN, row_blocks=True))
    else:
        loss = make_loss(**kwargs)
    if case == "small batch":
        td = batch(HAND_MIN_BLOCK_ROWS - 1)
    elif case == "float64":
        td = td.double()
        loss = loss.double()
    elif case == "1-D reward":
        td["next", "reward"] = td["next", "reward"].squeeze(-1)
    gradients = RowBlockTD3BCGradients(loss)
    if case == "autocast":
        with torch.autocast("cpu", dtype=torch.bfloat16):
            assert not gradients.applies(td)
        assert gradients.applies(td)
    else:
        assert not gradients.applies(td)


def method(hand_gradients: bool, **kwargs) -> FusedTD3BC:
    torch.manual_seed(0)
    return FusedTD3BC(observation_dim=OBS, context_dim=CTX, action_dim=ACT, hidden=HIDDEN,
                      hand_gradients=hand_gradients, normalizer=normalizer("global"), **kwargs)


@pytest.mark.parametrize("count", [1, 2])
def test_the_method_trains_as_with_autograd_and_repeats_exactly(threads, count):
    threads(count)
    data = [batch(count * MIN_BLOCK_ROWS, seed=s) for s in range(4)]
    runs = {}
    for name, hand in [("hand", True), ("again", True), ("autograd", False)]:
        learner = method(hand)
        torch.manual_seed(1)
        losses = [learner.update(td) for td in data]
        runs[name] = (losses, [p.detach().clone() for p in learner.parameters()])
    (hand_losses, hand_params), (again_losses, again_params) = runs["hand"], runs["again"]
    assert all(torch.equal(a, b) for a, b in zip(hand_params, again_params, strict=True))
    assert all(torch.equal(a[k], b[k]) for a, b in zip(hand_losses, again_losses, strict=True) for k in a.keys())
    assert [sorted(losses.keys()) for losses in hand_losses] == [["loss_qvalue"], ["loss_actor", "loss_qvalue"]] * 2
    for hand, reference in zip(hand_losses, runs["autograd"][0], strict=True):
        for key in reference.keys():
            torch.testing.assert_close(hand[key], reference[key], rtol=1e-4, atol=1e-5)
    for p, e in zip(hand_params, runs["autograd"][1], strict=True):
        torch.testing.assert_close(p, e, rtol=1e-4, atol=1e-5)
    assert torch.get_num_threads() == count  # the update gave PyTorch's threads back


def test_the_method_uses_it_only_where_it_applies(monkeypatch):
    calls = []
    original = RowBlockTD3BCGradients.qvalue
    monkeypatch.setattr(RowBlockTD3BCGradients, "qvalue", lambda self, td: calls.append(1) or original(self, td))
    learner, big = method(True), batch(torch.get_num_threads() * HAND_MIN_BLOCK_ROWS)
    learner.update(big)
    assert calls == [1]
    learner.update(batch(HAND_MIN_BLOCK_ROWS - 1))  # too few rows for the blocks: autograd's step
    assert calls == [1]
    method(False).update(big)
    assert calls == [1]
    assert copy.deepcopy(learner).update(big)["loss_qvalue"].isfinite()
