"""A user-style custom loss for the tests: TD3+BC whose actor loss is scaled by ``bc_weight``."""

from torchrl.objectives import TD3BCLoss


class BCWeightedTD3(TD3BCLoss):
    def __init__(self, *args, bc_weight: float = 1.0, **kwargs):
        super().__init__(*args, **kwargs)
        self.bc_weight = bc_weight

    def actor_loss(self, tensordict):
        loss, meta = super().actor_loss(tensordict)
        return self.bc_weight * loss, meta
