# TorchRL TensorboardLogger (needs `pip install tensorboard`).
backend: tensorboard
project: srtd-torchrl
