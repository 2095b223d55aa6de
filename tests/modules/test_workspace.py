"""The workspace hands a kept buffer out again only when nothing else holds it, and keeps no more than its budget."""

import pytest
import torch

from srtd_torchrl.modules import workspace
from srtd_torchrl.modules.workspace import Workspace


def test_this_python_and_pytorch_count_owners_as_the_workspace_expects():
    assert workspace._FREE is not None  # otherwise nothing is kept: correct, but every update faults its pages again


@pytest.mark.parametrize("holder", ["a Python reference", "a view", "a numpy array", "autograd's saved tensors"])
def test_a_buffer_held_anywhere_is_not_handed_out_again(holder):
    space = Workspace(min_bytes=0)
    x = torch.ones(3, 4, requires_grad=True)
    hold = {"a Python reference": lambda b: b, "a view": lambda b: b.view(12), "a numpy array": lambda b: b.numpy(),
            "autograd's saved tensors": lambda b: x * b}[holder]
    held = hold(space.empty(3, 4))
    pointer = space._buffers[(3, 4), torch.float32][0].data_ptr()
    other = space.empty(3, 4)
    assert other.data_ptr() != pointer
    del held, other
    assert space.empty(3, 4).data_ptr() == pointer  # free now: the same memory
    assert space.kept_bytes == 2 * 3 * 4 * 4  # the first buffer and the other one, each free again


def test_buffers_past_the_budget_are_not_kept():
    space = Workspace(min_bytes=0, max_bytes=100)
    first = space.empty(5, 5)  # 100 bytes: kept
    second = space.empty(5, 5)  # past the budget: a plain tensor
    assert space.kept_bytes == 100 and len(space._buffers[(5, 5), torch.float32]) == 1
    assert second.data_ptr() != first.data_ptr()


def test_small_buffers_are_left_to_the_allocator():
    space = Workspace(min_bytes=1024)
    small = space.empty(16, 15)  # 960 bytes
    big = space.empty(16, 16)
    assert space.kept_bytes == 1024 and ((16, 15), torch.float32) not in space._buffers
    del small, big


def test_buffers_are_kept_apart_by_dtype_and_sized_by_it():
    space = Workspace(min_bytes=0)
    full = space.empty(4, 8)
    half = space.empty(4, 8, dtype=torch.bfloat16)
    assert (full.dtype, half.dtype) == (torch.float32, torch.bfloat16)
    assert space.kept_bytes == 4 * 8 * 4 + 4 * 8 * 2
    pointers = full.data_ptr(), half.data_ptr()
    del full, half
    assert space.empty(4, 8, dtype=torch.bfloat16).data_ptr() == pointers[1]  # its own kind back, not the float32 one
