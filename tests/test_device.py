"""``device`` names: the CPU, CUDA devices that exist, ``auto``; anything else is refused with the key.
``matmul_precision``: the three PyTorch settings, and ``medium`` reaching the products.
bfloat16 asked of a device without bfloat16 products: a warning, and ``medium`` changing nothing.
``flush_denormal``: every compute thread probed, and a warning where they disagree."""

import subprocess
import sys
import warnings

import pytest
import torch
from torch import nn

import srtd_torchrl.device as device_module
from srtd_torchrl.device import (
    FlushDenormalWarning,
    ReducedPrecisionWarning,
    check_network_precision,
    flushing_threads,
    has_bf16_products,
    medium_rounds_products,
    module_device,
    resolve_device,
    set_flush_denormal,
    set_matmul_precision,
)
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


@pytest.fixture
def restore_matmul_precision():
    yield
    torch.set_float32_matmul_precision("highest")


CPU = torch.device("cpu")
CPU_HAS_BF16 = has_bf16_products(CPU)
MEDIUM_ROUNDS = medium_rounds_products(CPU)


@pytest.mark.skipif(not MEDIUM_ROUNDS, reason="needs a CPU whose products PyTorch rounds to bfloat16 at medium")
def test_medium_multiplies_float32_operands_rounded_to_bfloat16(restore_matmul_precision):
    torch.manual_seed(0)
    a, b = torch.randn(64, 32), torch.randn(32, 16)
    rounded, exact = a.bfloat16().float() @ b.bfloat16().float(), (a.double() @ b.double()).float()
    set_matmul_precision("medium")
    medium = a @ b
    assert medium.dtype == torch.float32
    torch.testing.assert_close(medium, rounded, rtol=0, atol=1e-4)  # up to the order of float32 accumulation
    assert (medium - exact).abs().max() > 1e-2
    set_matmul_precision("highest")
    torch.testing.assert_close(a @ b, exact, rtol=0, atol=1e-4)
    assert (a @ b - rounded).abs().max() > 1e-2


@pytest.mark.skipif(MEDIUM_ROUNDS, reason="needs a CPU whose products stay float32 at medium")
def test_medium_on_a_cpu_that_keeps_float32_products_warns_and_changes_no_product(restore_matmul_precision):
    torch.manual_seed(0)
    a, b = torch.randn(64, 32), torch.randn(32, 16)
    exact = a @ b
    reason = (r"PyTorch multiplies float32 matrices in float32 on this CPU \(\w+\) even at medium" if CPU_HAS_BF16
              else r"this CPU \(\w+\) has no bfloat16 products")
    with pytest.warns(ReducedPrecisionWarning, match=rf"^conf/train.yaml: matmul_precision=medium: {reason} .* "
                                                     r"this is an fp32 run"):
        set_matmul_precision("medium")
    assert torch.get_float32_matmul_precision() == "medium"
    assert torch.equal(a @ b, exact)


def test_reduced_precision_warns_only_where_the_device_lacks_bfloat16_products(monkeypatch, restore_matmul_precision):
    monkeypatch.setattr(device_module, "has_bf16_products", lambda device: device.type == "cuda")
    with pytest.warns(ReducedPrecisionWarning, match="^conf/method/cql.yaml: precision=bf16: this CPU .* use fp32"):
        check_network_precision("bf16", device=CPU, where="conf/method/cql.yaml")
    with pytest.warns(ReducedPrecisionWarning, match="^bench: --precision=medium: this CPU"):
        set_matmul_precision("medium", where="bench", key="--precision")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_network_precision("fp32", device=CPU, where="conf/method/cql.yaml")
        set_matmul_precision("high")
        check_network_precision("bf16", device=torch.device("cuda"), where="conf/method/cql.yaml")
        set_matmul_precision("medium", device=torch.device("cuda"))


@pytest.mark.parametrize("name", ["low", "bf16", ""])
def test_a_matmul_precision_pytorch_lacks_is_refused_with_the_choices(name, restore_matmul_precision):
    with pytest.raises(SrtdError, match=f"conf/train.yaml: matmul_precision: got '{name}', expected one of "
                                        "'highest', 'high', 'medium'"):
        set_matmul_precision(name)
    assert torch.get_float32_matmul_precision() == "highest"


@pytest.fixture
def restore_flush_denormal():
    yield
    torch.set_flush_denormal(False)


needs_two_threads = pytest.mark.skipif(torch.get_num_threads() < 2, reason="needs two intra-op threads")


@needs_two_threads
def test_the_probe_sees_that_threads_keep_the_setting_they_started_with(restore_flush_denormal):
    threads = torch.get_num_threads()
    assert flushing_threads() == [False] * threads  # this process's threads are running now, none flushing
    torch.set_flush_denormal(True)  # this thread only
    assert flushing_threads() == [True] + [False] * (threads - 1)
    torch.set_flush_denormal(False)
    assert flushing_threads() == [False] * threads


@needs_two_threads
def test_threads_that_started_with_the_other_setting_are_warned_of(restore_flush_denormal):
    threads = torch.get_num_threads()
    flushing_threads()  # the threads have started, not flushing
    with pytest.warns(FlushDenormalWarning, match=f"conf/train.yaml: flush_denormal=true: 1 of this process's "
                                                  f"{threads} compute threads flush subnormal floats"):
        set_flush_denormal(True)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        set_flush_denormal(False)  # every thread agrees again


@needs_two_threads
def test_set_before_the_first_parallel_op_every_thread_flushes_without_a_warning():
    code = ("import warnings, torch\n"
            "from srtd_torchrl.device import flushing_threads, set_flush_denormal\n"
            "with warnings.catch_warnings(record=True) as caught:\n"
            "    warnings.simplefilter('always')\n"
            "    set_flush_denormal(True)\n"
            "print(flushing_threads(), [str(w.message) for w in caught])\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == f"{[True] * torch.get_num_threads()} []"
