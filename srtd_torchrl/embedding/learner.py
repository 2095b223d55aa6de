"""The embedding stage as a :class:`~srtd_torchrl.methods.base.Learner`: SRTD or TE pre-training.

``sr_weight > 0`` trains SRTD (skill and task networks, L_SE + L_TE + L_PR + L_SR); ``sr_weight
== 0`` trains TE (task networks only, L_TE + L_PR). One AdamW step on the sum of the ``loss_*``
terms (each term only reaches the networks it should: L_SR sees the skill latent detached).
Defaults are appendix Table 3 and the authors' code: latent 4, n = 4, skill 3x256, task 2x256,
lr 1e-4, weight decay 1e-3, lambda 100, sr weight 1e-2.

Example:
    >>> learner = EmbeddingLearner(observation_dim=3, action_dim=2, n=2, skill_hidden=(8,), task_hidden=(8,))
    >>> type(learner.loss_module).__name__, learner.skill_decoder is not None
    ('SkillRegularizedTaskLoss', True)
    >>> EmbeddingLearner(observation_dim=3, action_dim=2, n=2, sr_weight=0.0).skill_decoder is None
    True
"""

from __future__ import annotations

from typing import Annotated

import torch
from tensordict import TensorDictBase

from srtd_torchrl.methods.base import Learner, step
from srtd_torchrl.modules.embeddings import SkillDecoder, SkillEncoder, TaskDecoder, TaskEncoder
from srtd_torchrl.modules.row_threads import PRODUCTS
from srtd_torchrl.objectives.embedding import SkillEmbeddingLoss, SkillRegularizedTaskLoss, TaskEmbeddingLoss
from srtd_torchrl.objectives.mmd import KERNELS
from srtd_torchrl.settings import NonNegative, OneOf, Positive, PositiveInt, Widths, checked


@checked
class EmbeddingLearner(Learner):
    """Skill and task embedding networks and their loss.

    Keyword Args:
        observation_dim: size of ``observation``.
        action_dim: size of ``action``.
        n: sub-trajectory length (windows of ``2n``, task encoder over ``n`` past steps).
        latent_dim: size of ``b`` and ``z``.
        skill_hidden: hidden sizes of ``q_phi`` and ``p_phi``.
        task_hidden: hidden sizes of ``q_theta`` and ``p_theta``.
        lr: AdamW learning rate.
        weight_decay: AdamW weight decay on every embedding network.
        mmd_weight: lambda of both prior terms.
        sr_weight: weight of L_SR; 0 gives TE.
        kernel: MMD kernel (``imq`` or ``rbf``).
        kernel_scale: kernel constant scale.
        residual_task_decoder: ``p_theta`` predicts ``s' - s`` instead of ``s'`` (not the paper's;
            see :class:`~srtd_torchrl.modules.embeddings.TaskDecoder`).
        row_blocks: run the networks' training batches in row blocks, one per thread, on numpy's
            one-thread BLAS (:mod:`~srtd_torchrl.modules.row_threads`; 1.2-1.3x per update on the
            benchmarks' CPU); ``False`` leaves them to PyTorch's kernels. Either rounds differently.
        precision: ``"fp32"``, or ``"bf16"``: the networks' forward is autocast's (each layer
            ``bf16(x @ W + b)``), their backward's products bfloat16 with float32 sums; the weights,
            the MMD and AdamW are float32. Needs a device with bfloat16 products (AVX512-BF16 or AMX on
            a CPU); 1.3-1.4x per update on the Zen 4 EPYC of ``benchmarks/README.md``.
    """

    def __init__(
        self, *, observation_dim: PositiveInt, action_dim: PositiveInt, n: PositiveInt = 4, latent_dim: PositiveInt = 4,
        skill_hidden: Widths = (256, 256, 256), task_hidden: Widths = (256, 256), lr: Positive = 1e-4,
        weight_decay: NonNegative = 1e-3, mmd_weight: NonNegative = 100.0, sr_weight: NonNegative = 1e-2,
        kernel: Annotated[str, OneOf(KERNELS)] = "imq", kernel_scale: Positive = 2.0,
        residual_task_decoder: bool = False, row_blocks: bool = True,
        precision: Annotated[str, OneOf(tuple(PRODUCTS))] = "fp32",
    ) -> None:
        super().__init__()
        sizes = dict(observation_dim=observation_dim, action_dim=action_dim, latent_dim=latent_dim,
                     row_blocks=row_blocks, precision=precision)
        prior = dict(mmd_weight=mmd_weight, kernel=kernel, kernel_scale=kernel_scale)
        self.n, self.latent_dim, self.sr_weight = n, latent_dim, float(sr_weight)
        self.task_encoder = TaskEncoder(**sizes, n=n, hidden=tuple(task_hidden))
        self.task_decoder = TaskDecoder(**sizes, hidden=tuple(task_hidden), residual=residual_task_decoder)
        task_loss = TaskEmbeddingLoss(self.task_encoder, self.task_decoder, **prior)
        self.skill_encoder = self.skill_decoder = None
        if sr_weight > 0:
            self.skill_encoder = SkillEncoder(**sizes, n=n, hidden=tuple(skill_hidden))
            self.skill_decoder = SkillDecoder(**sizes, hidden=tuple(skill_hidden))
            skill_loss = SkillEmbeddingLoss(self.skill_encoder, self.skill_decoder, **prior)
            self.loss_module = SkillRegularizedTaskLoss(skill_loss, task_loss, sr_weight=sr_weight)
        else:
            self.loss_module = task_loss
        self.optimizers = {"all": torch.optim.AdamW(self.loss_module.parameters(), lr=lr, weight_decay=weight_decay)}

    def _update(self, batch: TensorDictBase) -> dict[str, torch.Tensor]:
        out = self.loss_module(batch)
        losses = {k: out.get(k) for k in out.keys() if k.startswith("loss_")}
        step(self.optimizers["all"], sum(losses.values()))
        return losses | {k: out.get(k) for k in out.keys() if k.startswith("mmd_")}
