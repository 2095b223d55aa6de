# TorchRL WandbLogger (needs `pip install wandb`; offline unless WANDB_MODE says otherwise).
backend: wandb
project: srtd-torchrl
mode: offline
