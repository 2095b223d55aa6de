"""The embedding learner's ``precision``: bfloat16 products give an update close to float32's, and only those."""

import pytest
import torch

from srtd_torchrl.embedding import EmbeddingLearner
from tests.modules.test_row_threads import window_batch

SIZES = dict(observation_dim=5, action_dim=2, n=2, skill_hidden=(32, 32), task_hidden=(32,))


@pytest.mark.parametrize("row_blocks", [True, False])
def test_a_bfloat16_update_is_close_to_the_float32_one(row_blocks):
    td = window_batch(1100)  # every network in row blocks on up to two threads
    results = {}
    for precision in ("fp32", "bf16"):
        torch.manual_seed(0)
        learner = EmbeddingLearner(**SIZES, row_blocks=row_blocks, precision=precision)
        torch.manual_seed(1)  # the MMD's prior draws
        losses = learner.update(td)
        results[precision] = ([losses[k] for k in sorted(losses.keys())],
                              [p.grad.clone() for p in learner.parameters()])
        assert all(p.dtype == torch.float32 for p in learner.parameters())
    (losses32, grads32), (losses16, grads16) = results["fp32"], results["bf16"]
    for got, expected in zip(losses16, losses32, strict=True):
        torch.testing.assert_close(got, expected, rtol=5e-2, atol=1e-3)
    errors = [float((a - b).norm() / b.norm()) for a, b in zip(grads16, grads32, strict=True) if b.norm() > 0]
    assert max(errors) < 0.2 and min(errors) > 1e-5  # bfloat16's rounding, not float32's


def test_a_precision_it_does_not_have_is_refused():
    with pytest.raises(ValueError, match="precision"):
        EmbeddingLearner(**SIZES, precision="fp16")
