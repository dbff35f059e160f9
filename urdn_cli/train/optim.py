"""Ranger as its reference has it (lessw2020's Ranger, 2020): gradient centralisation, then
``torch.optim.RAdam``, wrapped in Lookahead (Zhang et al. 2019); and the one-cycle schedule.

Gradient centralisation (Yong et al. 2020) subtracts from the gradient of every weight with more than one
dimension (convolutions and fully connected layers) its mean over all dimensions but the first (the
output channel), before the moments are updated. Lookahead keeps slow weights φ beside the fast weights θ
that RAdam updates; every k steps φ ← φ + α·(θ − φ) and θ ← φ. The reference's defaults: k = 6, α = 0.5,
β = (0.95, 0.999), eps = 1e-5 (added to √v, as PyTorch's RAdam does), the rectification threshold
ρ_t > 5 (PyTorch's), and weight decay decoupled (θ ← θ − lr·wd·θ before the step, PyTorch's
``decoupled_weight_decay``). RAdam itself is PyTorch's (not rewritten here); ``tests/train/test_optim.py``
checks the whole update step for step against a transcription of the reference. The schedule is
``torch.optim.lr_scheduler.OneCycleLR`` on the inner RAdam, peaking at ``max_lr`` (4e-4), on the step
count; with a deadline (``urdn demo``) the same curve on the time left (``TimedOneCycle``).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import torch


class Lookahead:
    """Wrap an optimizer: ``step()`` runs the inner step, then every ``k`` steps pulls the fast
    weights to the slow ones. ``state_dict``/``load_state_dict`` cover both (for exact resume)."""

    def __init__(self, inner: torch.optim.Optimizer, k: int = 6, alpha: float = 0.5,
                 centralize: bool = False):
        if k < 1:
            raise ValueError(f"lookahead k must be >= 1, got {k}")
        if not 0 <= alpha <= 1:
            raise ValueError(f"lookahead alpha must be in [0, 1], got {alpha}")
        self.inner = inner
        self.k = k
        self.alpha = alpha
        self.counter = 0
        self.centralize = centralize
        self.slow = [[p.detach().clone() for p in g["params"]] for g in inner.param_groups]

    @property
    def param_groups(self):
        return self.inner.param_groups

    def zero_grad(self, set_to_none: bool = True) -> None:
        self.inner.zero_grad(set_to_none=set_to_none)

    @torch.no_grad()
    def step(self) -> None:
        if self.centralize:
            centralize_gradients(p for g in self.inner.param_groups for p in g["params"])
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
            "centralize": self.centralize,
            "slow": [[s.clone() for s in g] for g in self.slow],
        }

    def load_state_dict(self, state: dict) -> None:
        self.inner.load_state_dict(state["inner"])
        self.counter = int(state["counter"])
        self.k = int(state["k"])
        self.alpha = float(state["alpha"])
        self.centralize = bool(state.get("centralize", self.centralize))
        for mine, theirs in zip(self.slow, state["slow"], strict=True):
            for s, t in zip(mine, theirs, strict=True):
                s.copy_(t)


@torch.no_grad()
def centralize_gradients(params) -> None:
    """Gradient centralisation in place: ``g ← g − mean(g)`` over every dimension but the first, for each
    parameter whose gradient has more than one dimension (conv ``(O, I, kh, kw)``, linear ``(O, I)``);
    biases and norm weights ``(O,)`` are left as they are."""
    for p in params:
        g = p.grad
        if g is not None and g.dim() > 1:
            g.sub_(g.mean(dim=tuple(range(1, g.dim())), keepdim=True))


def ranger(params, lr: float = 4e-4, weight_decay: float = 0.0, k: int = 6, alpha: float = 0.5,
           beta1: float = 0.95, eps: float = 1e-5, centralize: bool = True) -> Lookahead:
    """Lookahead(RAdam(params)) with gradient centralisation: the reference Ranger's update (module
    docstring). ``params``: an iterable of tensors or of param-group dicts."""
    inner = torch.optim.RAdam(params, lr=lr, betas=(beta1, 0.999), eps=eps, weight_decay=weight_decay,
                              decoupled_weight_decay=True)
    return Lookahead(inner, k=k, alpha=alpha, centralize=centralize)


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


def one_cycle_at(fraction: float, max_lr: float, pct_start: float = 0.3, div_factor: float = 25.0,
                 final_div_factor: float = 1e3) -> float:
    """The one-cycle (cosine) learning rate at ``fraction`` (0..1, clipped) of the schedule: from
    ``max_lr / div_factor`` up to ``max_lr`` over the first ``pct_start``, then down to
    ``max_lr / (div_factor · final_div_factor)`` at 1 — ``OneCycleLR``'s two phases, on a continuous axis."""
    f = min(max(float(fraction), 0.0), 1.0)
    lo = max_lr / div_factor
    if f < pct_start:
        start, end, pct = lo, max_lr, f / pct_start
    else:
        start, end, pct = max_lr, lo / final_div_factor, (f - pct_start) / max(1.0 - pct_start, 1e-12)
    return end + (start - end) / 2.0 * (math.cos(math.pi * pct) + 1.0)


class TimedOneCycle:
    """The one-cycle schedule on the time to a deadline: after each step the learning rate is
    ``one_cycle_at(f)`` with ``f`` the larger of the share of the time from the start to ``deadline``
    that has passed and the share of ``total_steps`` done (so a run that reaches its step cap first still
    ends annealed). Time on ``clock`` (seconds; tests inject one). A run resumed from this schedule's
    ``state_dict`` goes on from the share it had reached, the time left now mapped to the share left.

    The scheduler interface the trainer uses: ``step()``, ``get_last_lr()``, ``state_dict()``,
    ``load_state_dict()``, ``total_steps``; ``fraction`` is the share reached."""

    kind = "timed_one_cycle"

    def __init__(self, opt: Lookahead, max_lr: float, total_steps: int, deadline: float,
                 clock: Callable[[], float], pct_start: float = 0.3, div_factor: float = 25.0,
                 final_div_factor: float = 1e3):
        self.inner = opt.inner
        self.max_lr, self.pct_start = float(max_lr), float(pct_start)
        self.div_factor, self.final_div_factor = float(div_factor), float(final_div_factor)
        self.total_steps = max(int(total_steps), 2)
        self.deadline, self.clock = float(deadline), clock
        self.start, self.start_fraction = clock(), 0.0
        self.steps, self.fraction = 0, 0.0
        self._set(self.fraction)

    def _set(self, fraction: float) -> None:
        lr = one_cycle_at(fraction, self.max_lr, self.pct_start, self.div_factor, self.final_div_factor)
        for g in self.inner.param_groups:
            g["lr"] = lr
        self._last_lr = [lr for _ in self.inner.param_groups]

    def time_fraction(self) -> float:
        """The share of the schedule the clock says has passed (0..1)."""
        span = self.deadline - self.start
        if span <= 0:
            return 1.0
        f = self.start_fraction + (1.0 - self.start_fraction) * (self.clock() - self.start) / span
        return min(max(f, 0.0), 1.0)

    def step(self) -> None:
        self.steps += 1
        self.fraction = max(self.fraction, self.time_fraction(), min(self.steps / self.total_steps, 1.0))
        self._set(self.fraction)

    def get_last_lr(self) -> list[float]:
        return list(self._last_lr)

    def state_dict(self) -> dict:
        return {"kind": self.kind, "total_steps": self.total_steps, "steps": self.steps, "fraction": self.fraction,
                "max_lr": self.max_lr, "pct_start": self.pct_start, "div_factor": self.div_factor,
                "final_div_factor": self.final_div_factor, "_last_lr": list(self._last_lr)}

    def load_state_dict(self, state: dict) -> None:
        """Go on from ``state``'s share (time restarts now, towards this schedule's deadline)."""
        self.steps = int(state.get("steps", 0))
        self.fraction = self.start_fraction = float(state.get("fraction", 0.0))
        self.start = self.clock()
        self._set(self.fraction)
