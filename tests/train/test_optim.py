"""Ranger = Lookahead(torch.optim.RAdam) and the one-cycle schedule."""

from __future__ import annotations

import copy

import pytest
import torch

from urdn_cli.train.optim import Lookahead, one_cycle, ranger


def _grad(p):
    return 2 * p.detach() - torch.tensor([1.0, -3.0])  # gradient of |p|² − p·(1, −3)


def test_lookahead_steps_against_manual_radam():
    p = torch.nn.Parameter(torch.tensor([0.5, 2.0]))
    opt = ranger([p], lr=0.1, k=2, alpha=0.5)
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
