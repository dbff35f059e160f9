"""Ranger: ``torch.optim.RAdam`` wrapped in Lookahead (Zhang et al. 2019), and the one-cycle schedule.

Lookahead keeps slow weights φ beside the fast weights θ that RAdam updates; every k steps
φ ← φ + α·(θ − φ) and θ ← φ. RAdam itself is PyTorch's (not rewritten here). The schedule is
``torch.optim.lr_scheduler.OneCycleLR`` on the inner RAdam, peaking at ``max_lr`` (4e-4).
"""

from __future__ import annotations

import torch


class Lookahead:
    """Wrap an optimizer: ``step()`` runs the inner step, then every ``k`` steps pulls the fast
    weights to the slow ones. ``state_dict``/``load_state_dict`` cover both (for exact resume)."""

    def __init__(self, inner: torch.optim.Optimizer, k: int = 5, alpha: float = 0.5):
        if k < 1:
            raise ValueError(f"lookahead k must be >= 1, got {k}")
        if not 0 <= alpha <= 1:
            raise ValueError(f"lookahead alpha must be in [0, 1], got {alpha}")
        self.inner = inner
        self.k = k
        self.alpha = alpha
        self.counter = 0
        self.slow = [[p.detach().clone() for p in g["params"]] for g in inner.param_groups]

    @property
    def param_groups(self):
        return self.inner.param_groups

    def zero_grad(self, set_to_none: bool = True) -> None:
        self.inner.zero_grad(set_to_none=set_to_none)

    @torch.no_grad()
    def step(self) -> None:
        self.inner.step()
        self.counter += 1
        if self.counter % self.k == 0:
            for group, slow in zip(self.inner.param_groups, self.slow, strict=True):
                for p, s in zip(group["params"], slow, strict=True):
                    s.add_(p.detach() - s, alpha=self.alpha)
                    p.copy_(s)

    def state_dict(self) -> dict:
        return {
            "inner": self.inner.state_dict(),
            "counter": self.counter,
            "k": self.k,
            "alpha": self.alpha,
            "slow": [[s.clone() for s in g] for g in self.slow],
        }

    def load_state_dict(self, state: dict) -> None:
        self.inner.load_state_dict(state["inner"])
        self.counter = int(state["counter"])
        self.k = int(state["k"])
        self.alpha = float(state["alpha"])
        for mine, theirs in zip(self.slow, state["slow"], strict=True):
            for s, t in zip(mine, theirs, strict=True):
                s.copy_(t)


def ranger(params, lr: float = 4e-4, weight_decay: float = 0.0, k: int = 5, alpha: float = 0.5) -> Lookahead:
    """Lookahead(RAdam(params)). ``params``: an iterable of tensors or of param-group dicts."""
    return Lookahead(torch.optim.RAdam(params, lr=lr, weight_decay=weight_decay), k=k, alpha=alpha)


def one_cycle(
    opt: Lookahead,
    max_lr: float,
    total_steps: int,
    pct_start: float = 0.3,
    div_factor: float = 25.0,
    final_div_factor: float = 1e3,
):
    """OneCycleLR (cosine) on the inner optimizer: lr rises from max_lr/div_factor to ``max_lr`` over
    ``pct_start`` of the steps, then anneals to max_lr/(div_factor·final_div_factor)."""
    return torch.optim.lr_scheduler.OneCycleLR(
        opt.inner,
        max_lr=max_lr,
        total_steps=max(int(total_steps), 2),
        pct_start=pct_start,
        anneal_strategy="cos",
        cycle_momentum=False,
        div_factor=div_factor,
        final_div_factor=final_div_factor,
    )
