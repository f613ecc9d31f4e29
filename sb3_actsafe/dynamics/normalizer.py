"""Per-dimension standardisation whose statistics live in registered buffers (so ``state_dict`` carries them)."""

from __future__ import annotations

import torch
from torch import Tensor, nn


class Normalizer(nn.Module):
    """
    Standardises the last dimension of a tensor: ``(x - mean) / std``.

    Dimensions whose standard deviation is (near) zero keep ``std = 1``, so a constant column (e.g. a cost that was
    never observed) maps to a constant instead of exploding.

    :param dim: size of the last dimension
    :param eps: standard deviations below this count as zero
    """

    mean: Tensor
    std: Tensor

    def __init__(self, dim: int, eps: float = 1e-6) -> None:
        super().__init__()
        self.dim = dim
        self.eps = eps
        self.register_buffer("mean", torch.zeros(dim))
        self.register_buffer("std", torch.ones(dim))

    @torch.no_grad()
    def fit(self, data: Tensor) -> None:
        """
        Refit the statistics on ``data``.

        :param data: samples of shape ``[N, dim]``
        """
        data = data.reshape(-1, self.dim).to(self.mean)
        self.mean.copy_(data.mean(dim=0))
        std = data.std(dim=0, correction=0) if data.shape[0] > 1 else torch.ones_like(self.std)
        self.std.copy_(torch.where(std < self.eps, torch.ones_like(std), std))

    def normalize(self, x: Tensor) -> Tensor:
        """
        :param x: raw values ``[..., dim]``
        :return: standardised values
        """
        return (x - self.mean) / self.std

    def denormalize(self, x: Tensor) -> Tensor:
        """
        :param x: standardised values ``[..., dim]``
        :return: raw values
        """
        return x * self.std + self.mean

    def extra_repr(self) -> str:
        return f"dim={self.dim}"
