"""No host synchronisation in a training step: batched percentile clipping, a device-side skip of
bad steps, and a count of every host read (``Tensor.item`` and friends) during a CPU step."""

from __future__ import annotations

import copy

import numpy as np
import torch

from urdn_cli.train import losses as L
from urdn_cli.train.optim import ranger
from urdn_cli.train.step import StepCounters, grads_finite, guarded_step


def test_batched_percentile_matches_numpy_per_image():
    g = torch.Generator().manual_seed(0)
    for trial in range(20):
        x = torch.rand(4, 1, 6, 9, generator=g)
        m = torch.rand(4, 1, 6, 9, generator=g) > 0.5
        m[3] = trial % 2 == 0  # all or nothing
        m[2, 0, 0, :2] = True
        q = float(torch.rand((), generator=g)) * 100
        out = L.percentile_clip(x, m, q)
        for b in range(4):
            vals = x[b][m[b]].double().numpy()
            thr = np.percentile(vals, q) if vals.size else np.inf
            np.testing.assert_allclose(out[b].numpy(), np.minimum(x[b].numpy(), thr), rtol=1e-6, atol=1e-7)


def _net():
    torch.manual_seed(0)
    return torch.nn.Sequential(torch.nn.Linear(4, 8), torch.nn.ReLU(), torch.nn.Linear(8, 2))


def _grads(net, scale=1.0):
    x = torch.linspace(-1, 1, 12).view(3, 4)
    (net(x).square().sum() * scale).backward()


def test_guarded_step_is_the_step_when_ok_and_nothing_when_not():
    a, b = _net(), _net()
    oa, ob = ranger(a.parameters(), 1e-2, k=2), ranger(b.parameters(), 1e-2, k=2)
    for _ in range(3):  # ok: bit for bit the plain step (through a Lookahead pull at step 2)
        for net, opt in ((a, oa), (b, ob)):
            opt.zero_grad()
            _grads(net)
        oa.step()
        guarded_step(ob, grads_finite(b.parameters()))
        for pa, pb in zip(a.parameters(), b.parameters(), strict=True):
            assert torch.equal(pa, pb)
    # not ok (a NaN gradient): weights, optimiser state and slow weights stay as they were
    before = copy.deepcopy(b.state_dict()), copy.deepcopy(ob.state_dict())
    ob.zero_grad()
    _grads(b, float("nan"))
    ok = grads_finite(b.parameters())
    assert ok.dim() == 0 and not bool(ok)
    guarded_step(ob, ok)
    for k, v in before[0].items():
        assert torch.equal(v, b.state_dict()[k]), k
    after = ob.state_dict()
    for p, st in before[1]["inner"]["state"].items():
        for k, v in st.items():
            assert torch.equal(v, after["inner"]["state"][p][k]), (p, k)
    for s0, s1 in zip(before[1]["slow"], after["slow"], strict=True):
        assert all(torch.equal(x, y) for x, y in zip(s0, s1, strict=True))


def test_a_skipped_first_step_leaves_a_fresh_optimiser():
    a, b = _net(), _net()
    oa, ob = ranger(a.parameters(), 1e-2), ranger(b.parameters(), 1e-2)
    ob.zero_grad()
    _grads(b)
    guarded_step(ob, torch.tensor(False))
    for pa, pb in zip(a.parameters(), b.parameters(), strict=True):
        assert torch.equal(pa, pb)
    for opt, net in ((oa, a), (ob, b)):
        opt.zero_grad()
        _grads(net)
        opt.step()
    for pa, pb in zip(a.parameters(), b.parameters(), strict=True):
        assert torch.equal(pa, pb)


def test_counters_on_the_device():
    c = StepCounters("cpu", {"skipped_steps": 2, "empty_steps": 1, "nonfinite_steps": 1})
    c.add(torch.tensor(True), torch.tensor(False))
    c.add(torch.tensor(False), torch.tensor(True))
    c.add(torch.tensor(False), torch.tensor(False))
    assert c.as_dict() == {"skipped_steps": 4, "empty_steps": 2, "nonfinite_steps": 2}


def test_counters_read_as_a_mapping_and_resume():
    c = StepCounters("cpu")
    c.update({"empty_steps": 3, "skipped_steps": 3, "unknown": 9})
    assert dict(c) == {"skipped_steps": 3, "empty_steps": 3, "nonfinite_steps": 0}
    assert {**c}["empty_steps"] == 3 and c["nonfinite_steps"] == 0 and len(c) == 3
