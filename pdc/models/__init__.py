"""Policy networks: the MLP actor-critic (later: CNN(-Siamese)-GRU, PULSE-X encoder/decoder/prior)."""

from pdc.models.mlp import MLPActorCritic

__all__ = ["MLPActorCritic"]
