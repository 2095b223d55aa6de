"""The checksum of a dataset's tensors, stored in ``dataset.json`` and verified on load."""

from __future__ import annotations

import hashlib

import numpy as np
from tensordict import TensorDictBase


def tensor_checksum(data: TensorDictBase) -> str:
    """SHA-256 over every leaf of ``data``: sorted key, dtype, shape, then the raw bytes.

    Example:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> td = TensorDict({"a": torch.zeros(2)}, batch_size=[2])
        >>> tensor_checksum(td).startswith("sha256:")
        True
    """
    digest = hashlib.sha256()
    keys = sorted(data.keys(include_nested=True, leaves_only=True), key=_key_name)
    for key in keys:
        tensor = data.get(key)
        digest.update(f"{_key_name(key)}|{tensor.dtype}|{tuple(tensor.shape)}|".encode())
        digest.update(np.ascontiguousarray(tensor.detach().cpu().numpy()).tobytes())
    return "sha256:" + digest.hexdigest()


def _key_name(key: str | tuple[str, ...]) -> str:
    return ".".join(key) if isinstance(key, tuple) else key
