# TorchRL CSVLogger: one CSV per logged scalar under the run folder.
backend: csv
project: srtd-torchrl
