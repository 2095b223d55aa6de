import copy
import math

import pytest
import torch
from tensordict import TensorDict
from torchrl.objectives import CQLLoss

from srtd_torchrl.modules import EnsembleMLP, make_qvalue, make_tanh_gaussian_actor
from srtd_torchrl.objectives import FusedCQLLoss
from tests.objectives.test_fused_td3bc import ACT, CTX, HIDDEN, OBS, batch
from tests.objectives.torchrl_pairs import assert_critic_grads_equal, copy_critics, copy_params

N = 3  # sampled actions of each kind per state


def fused_from_torchrl(reference: CQLLoss, actor, **kwargs) -> FusedCQLLoss:
    """A FusedCQLLoss holding exactly the reference's actor, critic and target-critic weights."""
    critics = EnsembleMLP(members=2, in_features=OBS + CTX + ACT, out_features=1, hidden=HIDDEN)
    fused = FusedCQLLoss(actor_network=copy.deepcopy(actor), qvalue_network=critics, num_random=N, **kwargs)
    copy_critics(fused, reference)
    copy_params(fused.actor_network, reference.actor_network_params)
    return fused


@pytest.fixture
def pair():
    torch.manual_seed(0)
    actor = make_tanh_gaussian_actor(observation_dim=OBS, context_dim=CTX, action_dim=ACT, hidden=HIDDEN)
    qvalue = make_qvalue(observation_dim=OBS, context_dim=CTX, action_dim=ACT, hidden=HIDDEN)
    reference = CQLLoss(actor_network=actor, qvalue_network=qvalue, action_spec=actor.spec, loss_function="l2",
                        num_random=N, alpha_init=0.5)
    reference.make_value_estimator(gamma=0.99)
    with torch.no_grad():  # targets apart from the online weights, so a mix-up would show
        for p in reference.target_qvalue_network_params.values(True, True):
            p.mul_(0.9)
    return reference, fused_from_torchrl(reference, actor, alpha_init=0.5)


def critic_grads(loss: torch.Tensor, net: EnsembleMLP) -> list[torch.Tensor]:
    return list(torch.autograd.grad(loss, [*net.weights, *net.biases], retain_graph=True))


def test_td_loss_and_gradients_equal_torchrl_cqlloss(pair):
    reference, fused = pair
    data = batch()
    torch.manual_seed(1)  # the same a' ~ pi(.|s') for both
    ref_loss, _ = reference.q_loss(data.clone())
    torch.manual_seed(1)
    loss, _, _ = fused.qvalue_loss(data)
    torch.testing.assert_close(loss, ref_loss)
    assert_critic_grads_equal(loss, ref_loss, fused.qvalue_network, reference)


def test_actor_and_temperature_losses_equal_torchrl_cqlloss(pair):
    reference, fused = pair
    data = batch()
    torch.manual_seed(2)
    ref_loss, ref_meta = reference.actor_loss(data.clone())
    torch.manual_seed(2)
    loss, log_prob = fused.actor_loss(data)
    torch.testing.assert_close(loss, ref_loss)
    torch.testing.assert_close(log_prob, ref_meta[reference.tensor_keys.log_prob])
    ref_grads = torch.autograd.grad(ref_loss, list(reference.actor_network_params.values(True, True)))
    for g, ref in zip(torch.autograd.grad(loss, list(fused.actor_network.parameters())), ref_grads, strict=True):
        torch.testing.assert_close(g, ref)
    assert all(w.grad is None for w in fused.qvalue_network.parameters())
    ref_alpha, _ = reference.alpha_loss({reference.tensor_keys.log_prob: log_prob})
    torch.testing.assert_close(fused.alpha_loss(log_prob), ref_alpha)


def member_q(net: EnsembleMLP, k: int, *inputs: torch.Tensor) -> torch.Tensor:
    """Critic ``k`` alone, layer by layer from its weights: ``[rows]``."""
    x = torch.cat(inputs, -1)
    for i, (w, b) in enumerate(zip(net.weights, net.biases, strict=True)):
        x = x @ w[k] + b[k, 0]
        x = x.relu() if i < len(net.weights) - 1 else x
    return x.squeeze(-1)


def reference_cql_term(fused: FusedCQLLoss, data: TensorDict, seed: int) -> torch.Tensor:
    """The conservative term as the CQL reference code writes it, from the loss's documented draws."""
    obs, ctx, act = data["observation"], data["task_context"], data["action"]
    n = obs.shape[0]
    torch.manual_seed(seed)
    with torch.no_grad():
        next_dist = fused.policy(data["next", "observation"], data["next", "task_context"])
        next_dist.rsample_and_log_prob()  # the TD target's a'
        uniform = torch.empty(n, N, ACT).uniform_(-1.0, 1.0)
        current, current_lp = fused.policy(obs, ctx).rsample_and_log_prob((N,))
        following, following_lp = next_dist.rsample_and_log_prob((N,))
    repeated = [x.repeat_interleave(N, 0) for x in (obs, ctx)]  # [n * N]: each state N times

    def per_sample(actions):  # [N, n, A] -> [n * N, A], sample j of state i at row i * N + j
        return actions.transpose(0, 1).reshape(n * N, ACT)

    total = 0.0
    for k in range(2):
        q_rand = member_q(fused.qvalue_network, k, *repeated, uniform.reshape(n * N, ACT)).view(n, N)
        q_curr = member_q(fused.qvalue_network, k, *repeated, per_sample(current)).view(n, N)
        q_next = member_q(fused.qvalue_network, k, *repeated, per_sample(following)).view(n, N)
        cat = torch.cat([q_rand - math.log(0.5 ** ACT), q_next - following_lp.T, q_curr - current_lp.T], 1)
        total = total + (torch.logsumexp(cat, dim=1) - member_q(fused.qvalue_network, k, obs, ctx, act)).mean()
    return total


def test_conservative_term_is_the_reference_log_sum_exp_over_all_sampled_actions(pair):
    _, fused = pair
    data = batch()
    expected = reference_cql_term(fused, data, seed=3)
    torch.manual_seed(3)
    _, loss_cql, _ = fused.qvalue_loss(data)
    torch.testing.assert_close(loss_cql, expected)
    for g, ref in zip(critic_grads(loss_cql, fused.qvalue_network), critic_grads(expected, fused.qvalue_network),
                      strict=True):
        torch.testing.assert_close(g, ref)


def test_chunking_the_critic_pass_changes_nothing(pair):
    _, fused = pair
    data = batch()
    values = []
    for chunk_rows in (1, 7, None):
        fused.chunk_rows = chunk_rows
        torch.manual_seed(4)
        td, cql, _ = fused.qvalue_loss(data)
        values.append((td, cql, critic_grads(td + cql, fused.qvalue_network)))
    for td, cql, grads in values[:-1]:
        torch.testing.assert_close(td, values[-1][0])
        torch.testing.assert_close(cql, values[-1][1])
        for g, ref in zip(grads, values[-1][2], strict=True):
            torch.testing.assert_close(g, ref)


@pytest.mark.parametrize("thresh, direction", [(1e3, -1.0), (-1e3, 1.0)])
def test_lagrange_weight_rises_when_the_gap_exceeds_its_threshold(pair, thresh, direction):
    reference, _ = pair
    actor = make_tanh_gaussian_actor(observation_dim=OBS, context_dim=CTX, action_dim=ACT, hidden=HIDDEN)
    fused = fused_from_torchrl(reference, actor, with_lagrange=True, lagrange_thresh=thresh)
    without = fused_from_torchrl(reference, actor)
    data = batch()
    torch.manual_seed(5)
    _, plain, _ = without.qvalue_loss(data)
    torch.manual_seed(5)
    _, loss_cql, extra = fused.qvalue_loss(data)
    torch.testing.assert_close(loss_cql, plain - 2 * thresh)  # alpha' = 1 at the start
    (grad,) = torch.autograd.grad(extra["loss_alpha_prime"], [fused.log_alpha_prime])
    assert -grad.sign() == direction  # gradient descent moves log alpha' this way
    assert "loss_alpha_prime" in fused.out_keys


def test_fixed_temperature_is_a_buffer_and_has_no_loss(pair):
    reference, _ = pair
    actor = make_tanh_gaussian_actor(observation_dim=OBS, context_dim=CTX, action_dim=ACT, hidden=HIDDEN)
    fused = fused_from_torchrl(reference, actor, fixed_alpha=True, alpha_init=0.3)
    out = fused(batch())
    assert "loss_alpha" not in out.keys() and "log_alpha" in dict(fused.named_buffers())
    assert float(out["alpha"]) == pytest.approx(0.3)


def test_entropy_bonus_enters_the_target_without_deterministic_backup(pair):
    reference, _ = pair
    actor = make_tanh_gaussian_actor(observation_dim=OBS, context_dim=CTX, action_dim=ACT, hidden=HIDDEN)
    losses = []
    for deterministic in (True, False):
        fused = fused_from_torchrl(reference, actor, deterministic_backup=deterministic)
        torch.manual_seed(6)
        losses.append(fused.qvalue_loss(batch())[0])
    assert not torch.allclose(losses[0], losses[1])


@pytest.mark.parametrize("kwargs, message", [({"num_random": 0}, "num_random: got 0"),
                                             ({"chunk_rows": 0}, "chunk_rows: got 0")])
def test_bad_sizes_are_refused(kwargs, message):
    actor = make_tanh_gaussian_actor(observation_dim=OBS, context_dim=CTX, action_dim=ACT, hidden=HIDDEN)
    critics = EnsembleMLP(members=2, in_features=OBS + CTX + ACT, out_features=1, hidden=HIDDEN)
    with pytest.raises(ValueError, match=message):
        FusedCQLLoss(actor_network=actor, qvalue_network=critics, **kwargs)
