"""The KL-adaptive learning rate the paper used (SKRL's KLAdaptiveLR rule)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class KLAdaptiveLR:
    """Divide the rate by `factor` when KL > `kl_factor` x `threshold`, multiply it when
    KL < `threshold` / `kl_factor`, and keep it within [`min_lr`, `max_lr`]."""

    lr: float
    threshold: float = 0.008
    kl_factor: float = 2.0
    factor: float = 1.5
    min_lr: float = 1e-6
    max_lr: float = 1e-2

    def update(self, kl: float) -> float:
        if kl > self.threshold * self.kl_factor:
            self.lr = max(self.lr / self.factor, self.min_lr)
        elif kl < self.threshold / self.kl_factor:
            self.lr = min(self.lr * self.factor, self.max_lr)
        return self.lr
