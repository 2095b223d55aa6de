"""Train a method under fp32 or one of the reduced precisions, for the tolerance tests."""

import pytest
import torch

from srtd_torchrl.device import medium_rounds_products, set_matmul_precision

# method.agent.precision=bf16 (autocast); matmul_precision=medium (bfloat16 products, a no-op on CPUs whose
# products PyTorch keeps in float32: tests/test_device.py checks that it then changes nothing)
MODES = ["bf16", pytest.param("matmul_medium", marks=pytest.mark.skipif(
    not medium_rounds_products(torch.device("cpu")), reason="PyTorch keeps this CPU's products in float32 at medium"))]


def train_in(mode: str, make, data, *, updates: int):
    """``(last losses, actions on data)`` of ``make(precision=...)`` after ``updates`` on ``data`` under
    ``mode`` (``"fp32"`` or one of :data:`MODES`); the process's matmul precision is restored after."""
    method = make(precision="bf16" if mode == "bf16" else "fp32")
    torch.manual_seed(1)
    set_matmul_precision("medium" if mode == "matmul_medium" else "highest")
    try:
        for _ in range(updates):
            losses = method.update(data)
    finally:
        set_matmul_precision("highest")
    return losses, method.policy(data.clone())["action"]
