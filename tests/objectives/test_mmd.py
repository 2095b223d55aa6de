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
