"""The producer side of the pipeline: behaviour policies that act in the suite envs and the
episodes they leave, written in the dataset format of :mod:`srtd_torchrl.data`."""

import srtd_torchrl  # noqa: F401  (first: it sets the OpenMP wait policy before SB3 and the rest load torch)
