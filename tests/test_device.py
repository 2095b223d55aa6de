"""``device`` names: the CPU, CUDA devices that exist, ``auto``; anything else is refused with the key."""

import pytest
import torch
from torch import nn

from srtd_torchrl.device import module_device, resolve_device
from srtd_torchrl.errors import SrtdError


def test_cpu_and_auto_without_a_gpu(monkeypatch):
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    assert resolve_device("cpu") == torch.device("cpu")
    assert resolve_device("auto") == torch.device("cpu")


def test_auto_takes_the_gpu_when_there_is_one(monkeypatch):
    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
    assert resolve_device("auto") == torch.device("cuda")


@pytest.mark.parametrize("name", ["gpu", "mps", "", "cuda:x"])
def test_a_name_that_is_not_a_device_is_refused_with_the_choices(name):
    with pytest.raises(SrtdError, match=f"conf/train.yaml: device: got '{name}', expected 'cpu', 'cuda'"):
        resolve_device(name)


def test_a_gpu_this_machine_lacks_is_refused(monkeypatch):
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    with pytest.raises(SrtdError, match="device: got 'cuda', but this machine has no CUDA device"):
        resolve_device("cuda")
    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
    monkeypatch.setattr(torch.cuda, "device_count", lambda: 2)
    assert resolve_device("cuda:1") == torch.device("cuda:1")
    with pytest.raises(SrtdError, match="got 'cuda:2', expected an index below 2"):
        resolve_device("cuda:2")


def test_the_place_named_in_the_error_is_the_callers():
    with pytest.raises(SrtdError, match="^bench: --device: got 'tpu'"):
        resolve_device("tpu", where="bench", key="--device")


def test_module_device_reads_parameters_then_buffers():
    assert module_device(nn.Linear(2, 2).to("meta")) == torch.device("meta")
    buffered = nn.Module()
    buffered.register_buffer("count", torch.zeros((), device="meta"))
    assert module_device(buffered) == torch.device("meta")
    assert module_device(nn.ReLU()) == torch.device("cpu")
