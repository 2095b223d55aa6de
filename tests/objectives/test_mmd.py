import pytest
import torch

from srtd_torchrl.objectives.mmd import kernel_matrix, mmd


@pytest.mark.parametrize("kernel", ["imq", "rbf"])
def test_mmd_is_near_zero_for_prior_samples_and_grows_with_a_shift(kernel):
    g = torch.Generator().manual_seed(0)
    prior = torch.randn(1024, 4, generator=g)
    same = mmd(torch.randn(1024, 4, generator=g), prior, kernel=kernel)
    shifted = [mmd(torch.randn(1024, 4, generator=g) + s, prior, kernel=kernel) for s in (0.5, 1.0, 3.0)]
    assert abs(float(same)) < 5e-3
    assert float(shifted[0]) < float(shifted[1]) < float(shifted[2]) and float(shifted[0]) > 10 * abs(float(same))


def test_imq_kernel_constant_follows_the_authors_code():
    x, y = torch.zeros(1, 4), torch.ones(1, 4)
    c = 2 * 4 * 2.0  # C = 2 * latent_dim * 2
    assert float(kernel_matrix(x, y)) == pytest.approx(c / (c + 4.0))


def test_mmd_needs_two_samples_and_a_known_kernel():
    with pytest.raises(ValueError):
        mmd(torch.zeros(1, 2), torch.zeros(1, 2))
    with pytest.raises(ValueError, match="unknown kernel"):
        kernel_matrix(torch.zeros(2, 2), torch.zeros(2, 2), kernel="cosine")


def reference_mmd(x, y, *, kernel="imq", scale=2.0):
    """The estimator as the package computed it before the blocked version: whole kernel matrices, autograd."""
    n = x.shape[0]
    off_diagonal = 1.0 - torch.eye(n, dtype=x.dtype)
    pairs = n * (n - 1)
    return ((kernel_matrix(x, x, kernel=kernel, scale=scale) * off_diagonal).sum() / pairs
            + (kernel_matrix(y, y, kernel=kernel, scale=scale) * off_diagonal).sum() / pairs
            - 2.0 * kernel_matrix(x, y, kernel=kernel, scale=scale).mean())


@pytest.mark.parametrize("kernel", ["imq", "rbf"])
@pytest.mark.parametrize("n, block_rows", [(2, 256), (7, 3), (300, 64), (1024, 256)])
def test_blocked_mmd_gives_the_whole_matrix_value_and_gradient(kernel, n, block_rows):
    g = torch.Generator().manual_seed(n)
    latent = torch.randn(n, 4, generator=g, dtype=torch.float64) * 1.5 + 0.3
    prior = torch.randn(n, 4, generator=g, dtype=torch.float64)
    exact = latent.clone().requires_grad_()
    reference_mmd(exact, prior, kernel=kernel).backward()
    blocked = latent.clone().requires_grad_()
    value = mmd(blocked, prior, kernel=kernel, block_rows=block_rows)
    value.backward()
    torch.testing.assert_close(value, reference_mmd(latent, prior, kernel=kernel), rtol=1e-10, atol=1e-12)
    torch.testing.assert_close(blocked.grad, exact.grad, rtol=1e-8, atol=1e-12)
    # in float32, as training runs it: as close to the float64 values as the whole-matrix version is
    latent32, prior32 = latent.float().requires_grad_(), prior.float()
    mmd(latent32, prior32, kernel=kernel, block_rows=block_rows).backward()
    torch.testing.assert_close(latent32.grad.double(), exact.grad, rtol=1e-4, atol=1e-6)


def test_mmd_without_a_gradient_and_a_prior_that_takes_none():
    g = torch.Generator().manual_seed(0)
    x, y = torch.randn(64, 4, generator=g), torch.randn(64, 4, generator=g)
    with torch.no_grad():
        torch.testing.assert_close(mmd(x.requires_grad_(), y), reference_mmd(x, y))
    with pytest.raises(ValueError, match="takes no gradient"):
        mmd(x, y.requires_grad_())


@pytest.mark.parametrize("kernel", ["imq", "rbf"])
def test_the_mmd_shared_over_the_row_blocks_threads_is_the_same(kernel):
    from srtd_torchrl.modules import row_threads
    from srtd_torchrl.modules.mlp import make_mlp

    g = torch.Generator().manual_seed(0)
    latent = torch.randn(1000, 4, generator=g, dtype=torch.float64) + 0.3
    prior = torch.randn(1000, 4, generator=g, dtype=torch.float64)
    exact = latent.clone().requires_grad_()
    reference_mmd(exact, prior, kernel=kernel).backward()
    threads = torch.get_num_threads()
    torch.set_num_threads(2)
    try:
        with row_threads.row_block_step():  # the row blocks take the cores: the MMD's blocks go to two threads
            row_threads.mlp_over_row_blocks(make_mlp(3, 2, hidden=(8,)), torch.randn(2048, 3))
            shared = latent.clone().requires_grad_()
            value = mmd(shared, prior, kernel=kernel, block_rows=96)
            value.backward()
    finally:
        torch.set_num_threads(threads)
    torch.testing.assert_close(value, reference_mmd(latent, prior, kernel=kernel), rtol=1e-10, atol=1e-12)
    torch.testing.assert_close(shared.grad, exact.grad, rtol=1e-8, atol=1e-12)
