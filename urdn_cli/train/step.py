"""An optimiser step that is skipped on the device: no host synchronisation to decide it.

A step must not change the weights when it had nothing to learn (``empty``) or produced a
non-finite gradient. Deciding that on the host (``bool(torch.isfinite(g).all())``) waits for the
GPU every step. Here the decision ``ok`` stays a 0-dim device tensor: the step runs, and every
tensor it may change (parameters, the optimiser's per-parameter state, Lookahead's slow weights) is
put back where ``ok`` is False with ``torch.where`` (a missing state, before the first real step,
goes back to zeros: what the optimiser starts from). Only the Lookahead counter, a Python int,
advances on a skipped step. Skip counters are kept as a device tensor (``StepCounters``), read on
the host only when they are logged or saved.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping

import torch
import torch.distributed as dist

from .ddp import Dist

COUNTERS = ("skipped_steps", "empty_steps", "nonfinite_steps")


def grads_finite(params) -> torch.Tensor:
    """0-dim bool tensor: every gradient of ``params`` (those that have one) is finite."""
    flags = [torch.isfinite(p.grad).all() for p in params if p.grad is not None]
    if not flags:
        return torch.ones((), dtype=torch.bool)
    return torch.stack(flags).all()


def all_ranks(ok: torch.Tensor, d: Dist) -> torch.Tensor:
    """``ok`` and-ed over the ranks (an all-reduce of the tensor; no host read)."""
    if not d.enabled:
        return ok
    t = ok.to(torch.int32)
    dist.all_reduce(t, op=dist.ReduceOp.MIN)
    return t > 0


def _tracked(opt) -> list[tuple[torch.Tensor, torch.Tensor | None, dict, str]]:
    """(tensor, snapshot or None for a state not created yet, owner dict, key) for every tensor the
    step may change; parameters are (param, snapshot, None, "")."""
    inner = getattr(opt, "inner", opt)
    out = []
    for group in inner.param_groups:
        for p in group["params"]:
            if p.grad is None:
                continue
            out.append((p.data, p.data.clone(), None, ""))
            state = inner.state.get(p, {})
            for k, v in state.items():
                if torch.is_tensor(v):
                    out.append((v, v.clone(), state, k))
    for slow in getattr(opt, "slow", []):
        for s in slow:
            out.append((s, s.clone(), None, ""))
    return out


@torch.no_grad()
def guarded_step(opt, ok: torch.Tensor) -> None:
    """``opt.step()`` that takes effect only where ``ok`` (0-dim bool, on the parameters' device)."""
    inner = getattr(opt, "inner", opt)
    before = _tracked(opt)
    had = {id(p) for g in inner.param_groups for p in g["params"] if inner.state.get(p)}
    opt.step()
    for t, snap, _, _ in before:
        torch.where(ok, t, snap, out=t)
    # state the step created (the first step of a parameter): back to the optimiser's zeros
    for group in inner.param_groups:
        for p in group["params"]:
            if p.grad is None or id(p) in had:
                continue
            for v in inner.state.get(p, {}).values():
                if torch.is_tensor(v):
                    torch.where(ok, v, torch.zeros_like(v), out=v)


def apply_step(opt, ok: torch.Tensor) -> None:
    """The optimiser step where ``ok``: on a GPU without a host read (``guarded_step``); on the CPU
    by reading ``ok`` (no device to wait for there), which spares the snapshot's memory traffic
    (about a quarter of a small CPU step)."""
    if ok.device.type == "cpu":
        if bool(ok):  # the one read of a CPU step: not a synchronisation
            opt.step()
        return
    guarded_step(opt, ok)


class StepCounters(Mapping):
    """Skipped / empty / non-finite step counts as one device tensor ``(3,)``; a read-only mapping
    name -> int whose reads (``dict(c)``, ``**c``, ``c[name]``) synchronise: use them when logging
    or saving, not in the step."""

    def __init__(self, device, start: dict | None = None):
        self.t = torch.zeros(len(COUNTERS), dtype=torch.long, device=device)
        self.update(start or {})

    def update(self, values: dict) -> None:
        """Set the counts named in ``values`` (a checkpoint's counters, on resume)."""
        cur = self.as_dict()
        cur.update({k: int(v) for k, v in values.items() if k in COUNTERS})
        self.t = torch.tensor([cur[k] for k in COUNTERS], dtype=torch.long, device=self.t.device)

    def add(self, ok: torch.Tensor, empty: torch.Tensor) -> None:
        """Count one step: skipped when not ``ok``; empty, or else non-finite, among the skipped."""
        skipped = ~ok
        self.t += torch.stack([skipped, skipped & empty, skipped & ~empty]).to(torch.long)

    def as_dict(self) -> dict[str, int]:
        """The counts on the host (a synchronisation)."""
        return dict(zip(COUNTERS, (int(v) for v in self.t.tolist()), strict=True))

    def __getitem__(self, key: str) -> int:
        return self.as_dict()[key]

    def __iter__(self) -> Iterator[str]:
        return iter(COUNTERS)

    def __len__(self) -> int:
        return len(COUNTERS)


def make_capturable(opt, device: torch.device) -> None:
    """On CUDA, keep RAdam's step counts on the device (``capturable``), so that ``guarded_step``
    can put them back without a host read. Call after building the optimiser and after loading its
    state (a checkpoint from a CPU run stores them on the CPU)."""
    if torch.device(device).type != "cuda":
        return
    inner = getattr(opt, "inner", opt)
    for group in inner.param_groups:
        group["capturable"] = True
    for p, st in inner.state.items():
        if torch.is_tensor(st.get("step")):
            st["step"] = st["step"].to(device=p.device, dtype=torch.float32)
