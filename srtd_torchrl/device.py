"""Where a run's networks live and how precisely they multiply: ``device`` and ``matmul_precision``
in ``conf/train.yaml``.

Only the networks and their batches move. The datasets stay in their CPU memmaps (the trainer
sends each sampled batch to the device), evaluation steps its environments on the CPU and sends
each step's observations to the policy's device, and the embedding stage hands its frozen encoder
back on the CPU, where the data is annotated and the rolling evaluation context is encoded.

``matmul_precision`` is PyTorch's own float32 matrix-product setting
(:func:`torch.set_float32_matmul_precision`), for the whole process: ``highest`` (IEEE float32, the
default), ``high`` (TensorFloat-32 on GPUs that have it; float32 on the CPUs measured here) or
``medium`` (also bfloat16 products with float32 accumulation: oneDNN on CPUs with AMX, and GPUs).
Weights, activations, optimizer state and every other op stay float32, unlike
``method.precision=bf16``, which autocasts the networks. Both need a device that multiplies
bfloat16 in hardware (:func:`has_bf16_products`): elsewhere ``medium`` changes nothing and bf16
networks run on slow reference kernels (on a 2-core AVX2 EPYC, TD3+BC's bf16 step ran 43x slower
than its fp32 one), and :func:`set_matmul_precision` and :func:`check_network_precision` warn.
``medium`` can change nothing on a CPU with bfloat16 products too: on a Zen 4 EPYC (AVX512-BF16, no
AMX) PyTorch 2.13's float32 products stayed IEEE float32 at ``medium``, so
:func:`medium_rounds_products` probes one product rather than trusting the CPU's features.

``flush_denormal`` flushes subnormal floats to zero (FTZ/DAZ) on the CPU. Each CPU thread keeps
the setting it started with, so a process's intra-op (OpenMP) threads follow it only when it is
set before the process's first parallel op; :func:`set_flush_denormal` probes every thread and
warns where they disagree (threads started by an earlier job of a sweep with the other setting).

Example:
    >>> from torch import nn
    >>> resolve_device("cpu")
    device(type='cpu')
    >>> module_device(nn.Linear(2, 2))
    device(type='cpu')
    >>> set_matmul_precision("highest")
    >>> torch.get_float32_matmul_precision()
    'highest'
    >>> check_network_precision("fp32", device=torch.device("cpu"), where="conf/method/td3bc.yaml")
    >>> len(flushing_threads()) == torch.get_num_threads()
    True
"""

from __future__ import annotations

import itertools
import warnings

import torch
from torch import nn

from srtd_torchrl.errors import SrtdError

CPU = torch.device("cpu")
CHOICES = "'cpu', 'cuda', 'cuda:<index>' or 'auto'"
MATMUL_PRECISIONS = ("highest", "high", "medium")
PROBE_SLICE = 1 << 16  # elements per thread: above ATen's parallel grain (32,768), so every thread gets a slice
SUBNORMAL_BITS = 1 << 20  # float32 bits of 2**-129, a subnormal


def resolve_device(name: str, *, where: str = "conf/train.yaml", key: str = "device") -> torch.device:
    """The ``torch.device`` that ``name`` asks for; ``auto`` is the first GPU when there is one, else the CPU.

    Raises :class:`~srtd_torchrl.errors.SrtdError` naming ``where`` and ``key`` for a name that is not a
    device, or a GPU this machine does not have.
    """
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    try:
        device = torch.device(name)
    except (RuntimeError, TypeError):
        raise SrtdError(where, key, f"got {name!r}, expected {CHOICES}") from None
    if device.type == "cpu":
        return device
    if device.type != "cuda":
        raise SrtdError(where, key, f"got {name!r}, expected {CHOICES}")
    count = torch.cuda.device_count() if torch.cuda.is_available() else 0
    if count == 0:
        raise SrtdError(where, key, f"got {name!r}, but this machine has no CUDA device (torch "
                        f"{torch.__version__}); use 'cpu' or 'auto'")
    if device.index is not None and device.index >= count:
        raise SrtdError(where, key, f"got {name!r}, expected an index below {count} (the CUDA devices here)")
    return device


def module_device(module: nn.Module) -> torch.device:
    """The device of ``module``'s first parameter or buffer (the CPU for a module with neither)."""
    tensor = next(itertools.chain(module.parameters(), module.buffers()), None)
    return torch.device("cpu") if tensor is None else tensor.device


def has_bf16_products(device: torch.device) -> bool:
    """Whether ``device`` multiplies bfloat16 matrices in hardware: a CPU with AVX512-BF16 or AMX (as
    oneDNN reports it), or a GPU with native bfloat16."""
    if device.type == "cpu":
        return bool(torch.ops.mkldnn._is_mkldnn_bf16_supported())
    return device.type == "cuda" and torch.cuda.is_bf16_supported(including_emulation=False)


def medium_rounds_products(device: torch.device) -> bool:
    """Whether ``matmul_precision=medium`` gives bfloat16 products on ``device``: on a CPU, a probe product
    under ``medium`` is further from float64's than float32 rounding allows; on a GPU, :func:`has_bf16_products`."""
    if not has_bf16_products(device):
        return False
    if device.type != "cpu":
        return True
    g = torch.Generator().manual_seed(0)
    a, b = torch.randn(64, 32, generator=g), torch.randn(32, 16, generator=g)
    before = torch.get_float32_matmul_precision()
    torch.set_float32_matmul_precision("medium")
    try:
        medium = a @ b
    finally:
        torch.set_float32_matmul_precision(before)
    return bool((medium.double() - a.double() @ b.double()).abs().max() > 1e-3)  # bfloat16 operands: about 5e-2


class ReducedPrecisionWarning(UserWarning):
    """A run asked for bfloat16 arithmetic that its device does not have."""


def set_matmul_precision(name: str, *, device: torch.device = CPU, where: str = "conf/train.yaml",
                         key: str = "matmul_precision") -> None:
    """Set this process's float32 matrix-product precision (``highest``, ``high`` or ``medium``).

    Raises :class:`~srtd_torchrl.errors.SrtdError` naming ``where`` and ``key`` for any other name;
    warns (:class:`ReducedPrecisionWarning`) when ``medium`` leaves a ``device``'s float32 products IEEE
    float32 (:func:`medium_rounds_products`): a device without bfloat16 products, or a CPU whose products
    PyTorch keeps in float32 anyway.
    """
    if name not in MATMUL_PRECISIONS:
        raise SrtdError(where, key, f"got {name!r}, expected one of {', '.join(map(repr, MATMUL_PRECISIONS))}")
    torch.set_float32_matmul_precision(name)
    if name == "medium" and not medium_rounds_products(device):
        reason = (_lacks_bf16(device) if not has_bf16_products(device) else
                  f"PyTorch multiplies float32 matrices in float32 on this CPU "
                  f"({torch.backends.cpu.get_cpu_capability()}) even at medium (a probe product matched float32)")
        warnings.warn(f"{where}: {key}=medium: {reason}, so its float32 products stay IEEE float32 "
                      "and this is an fp32 run", ReducedPrecisionWarning, stacklevel=2)


def check_network_precision(precision: str, *, device: torch.device, where: str, key: str = "precision") -> None:
    """Warn (:class:`ReducedPrecisionWarning`) when ``precision="bf16"`` networks are to run on a ``device``
    without bfloat16 products, where bfloat16 matrix products run on slow reference kernels."""
    if precision == "bf16" and not has_bf16_products(device):
        warnings.warn(f"{where}: {key}=bf16: {_lacks_bf16(device)}, so bfloat16 matrix products run on slow "
                      "reference kernels (TD3+BC's bf16 step ran 43x slower than its fp32 one on a 2-core AVX2 "
                      "EPYC); use fp32", ReducedPrecisionWarning, stacklevel=2)


def _lacks_bf16(device: torch.device) -> str:
    if device.type == "cpu":
        return f"this CPU ({torch.backends.cpu.get_cpu_capability()}) has no bfloat16 products (AVX512-BF16 or AMX)"
    return f"{device} has no native bfloat16 products"


class FlushDenormalWarning(UserWarning):
    """Some of this process's compute threads do not have the ``flush_denormal`` setting a run asked for."""


def flushing_threads() -> list[bool]:
    """Whether each intra-op thread of this process flushes subnormal floats to zero, in thread order.

    A probe: one parallel op doubles a subnormal on an equal slice per thread. The subnormal is
    made from its bits, so no flushing arithmetic touches it on the way in.
    """
    threads = torch.get_num_threads()
    subnormal = torch.full((threads, PROBE_SLICE), SUBNORMAL_BITS, dtype=torch.int32).view(torch.float32)
    return ((subnormal * 2) == 0).all(1).tolist()


def set_flush_denormal(enabled: bool, *, where: str = "conf/train.yaml", key: str = "flush_denormal") -> None:
    """Flush subnormal floats to zero on this thread (``enabled``) or stop, then check every intra-op thread.

    Warns, naming ``where`` and ``key``, when some threads keep the other setting (they started before
    it changed, as in the process of an earlier job of a sweep) or the CPU cannot flush.
    """
    supported = torch.set_flush_denormal(enabled)
    states = flushing_threads()
    if all(state == enabled for state in states):
        return
    if enabled and not supported:
        reason = "this CPU cannot flush subnormal floats (no FTZ/DAZ); the run goes on without"
    else:
        reason = (f"{sum(states)} of this process's {len(states)} compute threads flush subnormal floats. A thread "
                  "keeps the setting it started with, and these started before this one was set (by an earlier job "
                  "of a sweep, whose launcher runs jobs in one process or reuses its workers), so subnormal values "
                  "differ from a fresh process's run; keep one flush_denormal per sweep")
    warnings.warn(f"{where}: {key}={str(enabled).lower()}: {reason}", FlushDenormalWarning, stacklevel=2)
