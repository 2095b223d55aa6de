"""Where a run's networks live: ``device`` in ``conf/train.yaml`` (``cpu``, ``cuda``, ``cuda:N``, ``auto``).

Only the networks and their batches move. The datasets stay in their CPU memmaps (the trainer
sends each sampled batch to the device), evaluation steps its environments on the CPU and sends
each step's observations to the policy's device, and the embedding stage hands its frozen encoder
back on the CPU, where the data is annotated and the rolling evaluation context is encoded.

Example:
    >>> from torch import nn
    >>> resolve_device("cpu")
    device(type='cpu')
    >>> module_device(nn.Linear(2, 2))
    device(type='cpu')
"""

from __future__ import annotations

import itertools

import torch
from torch import nn

from srtd_torchrl.errors import SrtdError

CHOICES = "'cpu', 'cuda', 'cuda:<index>' or 'auto'"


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
