"""Offline multi-task methods: networks + a TorchRL loss + an update rule, built from ``conf/method``."""

from srtd_torchrl.methods.base import Learner, OfflineMethod
from srtd_torchrl.methods.cds import CDS
from srtd_torchrl.methods.cql import CQL
from srtd_torchrl.methods.fused_cql import FusedCQL
from srtd_torchrl.methods.fused_td3bc import FusedTD3BC
from srtd_torchrl.methods.pcgrad import FusedPCGradTD3BC, PCGrad, PCGradTD3BC
from srtd_torchrl.methods.td3bc import TD3BC

__all__ = ["CDS", "CQL", "TD3BC", "FusedCQL", "FusedPCGradTD3BC", "FusedTD3BC", "Learner", "OfflineMethod", "PCGrad",
           "PCGradTD3BC"]
