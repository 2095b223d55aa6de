"""srtd-torchrl: Skills Regularized Task Decomposition for multi-task offline RL, on TorchRL.

The pipeline, one sub-package per stage: ``envs`` (suites), ``data`` (the dataset format,
store, mixes and replay buffers); the producer side lives in the ``data_collection`` package.
"""

__version__ = "0.1.0"
