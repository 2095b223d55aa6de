import torch

from srtd_torchrl.objectives import td3bc_lambda


def test_lambda_is_alpha_over_the_mean_absolute_q():
    q = torch.tensor([[2.0, -4.0], [1.0, -1.0]])
    assert td3bc_lambda(q, alpha=2.5).item() == 2.5 / 2.0


def test_lambda_carries_no_gradient_back_to_q():
    q = torch.tensor([1.0, -3.0], requires_grad=True)
    (td3bc_lambda(q, alpha=1.0) * q).sum().backward()
    torch.testing.assert_close(q.grad, torch.full_like(q, 0.5))  # d(lambda q)/dq = lambda when lambda is detached
