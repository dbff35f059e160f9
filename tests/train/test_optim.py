"""Ranger (gradient centralisation, torch.optim.RAdam, Lookahead) against its reference, and the one-cycle schedule."""

from __future__ import annotations

import copy
import math

import pytest
import torch

from urdn_cli.train.optim import Lookahead, one_cycle, ranger


def _grad(p):
    return 2 * p.detach() - torch.tensor([1.0, -3.0])  # gradient of |p|² − p·(1, −3)


def reference_ranger(params, lr, alpha=0.5, k=6, betas=(0.95, 0.999), eps=1e-5, weight_decay=0.0, sma_threshold=5):
    """A transcription, in plain tensor arithmetic, of the reference Ranger's update (lessw2020,
    ``ranger.py`` 20.4.11: gradient centralisation on every weight with more than one dimension, RAdam's
    moments and rectified step, decoupled weight decay, Lookahead at the parameter level). Returns a
    ``step()`` closure over its own state."""
    state = [{"step": 0, "m": torch.zeros_like(p), "v": torch.zeros_like(p), "slow": p.detach().clone()}
             for p in params]
    b1, b2 = betas

    @torch.no_grad()
    def step():
        for p, st in zip(params, state, strict=True):
            g = p.grad.clone()
            if g.dim() > 1:
                g -= g.mean(dim=tuple(range(1, g.dim())), keepdim=True)
            st["step"] += 1
            t = st["step"]
            st["v"].mul_(b2).add_((1 - b2) * g * g)
            st["m"].mul_(b1).add_((1 - b1) * g)
            b2t = b2 ** t
            sma_max = 2 / (1 - b2) - 1
            sma = sma_max - 2 * t * b2t / (1 - b2t)
            if sma > sma_threshold:
                size = math.sqrt((1 - b2t) * (sma - 4) / (sma_max - 4) * (sma - 2) / sma * sma_max / (sma_max - 2))
                size /= 1 - b1 ** t
            else:
                size = 1.0 / (1 - b1 ** t)
            if weight_decay:
                p -= weight_decay * lr * p
            if sma > sma_threshold:
                p -= size * lr * st["m"] / (st["v"].sqrt() + eps)
            else:
                p -= size * lr * st["m"]
            if t % k == 0:
                st["slow"] += alpha * (p - st["slow"])
                p.copy_(st["slow"])

    return step


def _small_net(seed: int) -> torch.nn.Module:
    torch.manual_seed(seed)
    return torch.nn.Sequential(torch.nn.Conv2d(3, 4, 3), torch.nn.BatchNorm2d(4), torch.nn.ReLU(),
                               torch.nn.Flatten(), torch.nn.Linear(4 * 4 * 4, 2)).double()


@pytest.mark.parametrize("weight_decay", [0.0, 1e-2])
def test_ranger_steps_as_the_reference_does(weight_decay):
    # a conv, a norm layer and a linear layer (so centralisation applies to some gradients and not others),
    # in float64, 14 steps: the first five un-rectified (ρ_t <= 5), Lookahead pulls at steps 6 and 12
    net, ref_net = _small_net(0), _small_net(0)
    opt = ranger(net.parameters(), lr=3e-2, weight_decay=weight_decay)
    ref_params = list(ref_net.parameters())
    ref_step = reference_ranger(ref_params, lr=3e-2, weight_decay=weight_decay)
    gen = torch.Generator().manual_seed(1)
    for _ in range(14):
        x = torch.randn(5, 3, 6, 6, generator=gen, dtype=torch.float64)
        target = torch.randn(5, 2, generator=gen, dtype=torch.float64)
        for model in (net, ref_net):
            model.zero_grad()
            torch.nn.functional.mse_loss(model(x), target).backward()
        opt.step()
        ref_step()
        for a, b in zip(net.parameters(), ref_params, strict=True):
            torch.testing.assert_close(a.detach(), b.detach(), rtol=1e-10, atol=1e-12)  # float64
    start = _small_net(0).parameters()
    moved = sum(float((a - b).detach().abs().sum()) for a, b in zip(net.parameters(), start, strict=True))
    assert moved > 1e-2  # the comparison is not of two frozen networks


def test_centralisation_removes_the_mean_of_weights_only():
    from urdn_cli.train.optim import centralize_gradients

    w = torch.nn.Parameter(torch.zeros(3, 2, 2))
    b = torch.nn.Parameter(torch.zeros(3))
    w.grad = torch.arange(12.0).reshape(3, 2, 2)
    b.grad = torch.tensor([1.0, 2.0, 6.0])
    centralize_gradients([w, b])
    # each output channel's gradient loses its own mean (1.5, 5.5, 9.5); a bias is untouched
    torch.testing.assert_close(w.grad, torch.tensor([-1.5, -0.5, 0.5, 1.5]).repeat(3).reshape(3, 2, 2))
    torch.testing.assert_close(b.grad, torch.tensor([1.0, 2.0, 6.0]))


def test_without_centralisation_it_is_radam_with_lookahead():
    p = torch.nn.Parameter(torch.tensor([0.5, 2.0]))
    opt = ranger([p], lr=0.1, k=2, alpha=0.5, beta1=0.9, eps=1e-8, centralize=False)
    # the reference: plain RAdam on a copy, with the Lookahead rule applied by hand
    q = torch.nn.Parameter(p.detach().clone())
    ref = torch.optim.RAdam([q], lr=0.1)
    slow = q.detach().clone()
    for step in range(1, 7):
        p.grad = _grad(p)
        opt.step()
        q.grad = _grad(q)
        ref.step()
        if step % 2 == 0:
            with torch.no_grad():
                slow += 0.5 * (q - slow)
                q.copy_(slow)
        torch.testing.assert_close(p.detach(), q.detach(), rtol=0, atol=1e-7)
    assert isinstance(opt.inner, torch.optim.RAdam)


def test_lookahead_pull_by_hand():
    # an inner optimiser that moves by exactly +1 per step: after k=2 steps fast = 2, slow = 0 + 0.5·2
    p = torch.nn.Parameter(torch.zeros(1))
    sgd = torch.optim.SGD([p], lr=1.0)
    la = Lookahead(sgd, k=2, alpha=0.5)
    for expected in (1.0, 1.0, 2.0, 2.0):
        p.grad = torch.full((1,), -1.0)
        la.step()
        assert float(p.detach()) == pytest.approx(expected)


def test_lookahead_state_round_trip():
    p = torch.nn.Parameter(torch.tensor([0.5, 2.0]))
    opt = ranger([p], lr=0.1, k=3)
    for _ in range(4):
        p.grad = _grad(p)
        opt.step()
    state = copy.deepcopy(opt.state_dict())  # as a checkpoint file would hold it
    p2 = torch.nn.Parameter(p.detach().clone())
    opt2 = ranger([p2], lr=0.1, k=3)
    opt2.load_state_dict(state)
    for _ in range(3):
        p.grad, p2.grad = _grad(p), _grad(p2)
        opt.step()
        opt2.step()
    torch.testing.assert_close(p, p2, rtol=0, atol=0)


def test_one_cycle_peaks_at_max_lr():
    p = torch.nn.Parameter(torch.zeros(1))
    opt = ranger([p], lr=4e-4)
    sched = one_cycle(opt, 4e-4, total_steps=100, pct_start=0.3, div_factor=25, final_div_factor=1e3)
    lrs = []
    for _ in range(100):
        lrs.append(sched.get_last_lr()[0])
        p.grad = torch.zeros(1)
        opt.step()
        sched.step()
    assert lrs[0] == pytest.approx(4e-4 / 25)
    assert max(lrs) == pytest.approx(4e-4, rel=1e-3)
    assert lrs.index(max(lrs)) in (29, 30)
    assert lrs[-1] == pytest.approx(4e-4 / 25 / 1e3, rel=0.05)
    assert opt.param_groups[0]["lr"] == opt.inner.param_groups[0]["lr"]
