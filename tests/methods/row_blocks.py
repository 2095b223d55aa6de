"""What the methods' tests share about the networks in row blocks: the same updates as PyTorch's kernels."""

from collections.abc import Callable

import torch

from srtd_torchrl.modules import row_threads


def assert_row_blocks_take_pytorch_s_steps(make: Callable[..., torch.nn.Module], batch, monkeypatch,
                                           updates: int = 2) -> None:
    """``make(row_blocks=...)`` trained on ``batch`` on one thread: the row blocks run, and their losses and
    weights after ``updates`` updates are PyTorch's to float32 rounding."""
    calls = []
    apply = row_threads._RowBlocksMLP.apply
    monkeypatch.setattr(row_threads._RowBlocksMLP, "apply", lambda *args: calls.append(1) or apply(*args))
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        runs = []
        for row_blocks in (True, False):
            method, losses = make(row_blocks=row_blocks), []
            for update in range(updates):
                torch.manual_seed(update)
                losses.append(method.update(batch))
            runs.append((losses, [p.detach() for p in method.parameters()]))
            if row_blocks:
                assert calls, "no network ran in row blocks"
                calls_with = len(calls)
        assert len(calls) == calls_with, "row_blocks=False ran row blocks"
    finally:
        torch.set_num_threads(before)
    (losses, weights), (reference_losses, reference_weights) = runs
    for got, expected in zip(losses, reference_losses, strict=True):
        assert got.keys() == expected.keys()
        for key in expected.keys():
            torch.testing.assert_close(got[key], expected[key], rtol=1e-4, atol=1e-5)
    for got, expected in zip(weights, reference_weights, strict=True):
        torch.testing.assert_close(got, expected, rtol=1e-4, atol=1e-5)
