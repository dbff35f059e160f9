"""No host synchronisation in a training step: batched percentile clipping, a device-side skip of
bad steps, and a count of every host read (``Tensor.item`` and friends) during a CPU step."""

from __future__ import annotations

import copy

import numpy as np
import pytest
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


HOST_READS = ("item", "__bool__", "__int__", "__float__", "__index__", "tolist", "nonzero", "unique",
              "masked_select")


def _count_host_reads(monkeypatch, log: list, active: list) -> None:
    """Patch every Python-level way of reading a tensor back (and the data-dependent-shape ops,
    which synchronise inside): while ``active`` is non-empty each call is appended to ``log``.
    RAdam's own reads of its CPU step counter (torch.optim's non-capturable path) are not host
    reads of device data; on CUDA the trainer makes them capturable (device tensors). Nor are the
    camera models' reads of their parameters in the fused projection (``urdn_cli/cameras/``): the
    warp hands them the CPU copy ``WarpGeometry.params_host`` (checked below)."""
    import sys

    def wrap(name, fn):
        def inner(self, *a, **kw):
            if active:
                f = sys._getframe(1)
                where = f.f_code.co_filename.replace("\\", "/")
                if "torch/optim/" not in where and "urdn_cli/cameras/" not in where:
                    log.append((name, f.f_code.co_filename.rsplit("/", 1)[-1], f.f_lineno))
            return fn(self, *a, **kw)
        return inner

    for name in HOST_READS:
        monkeypatch.setattr(torch.Tensor, name, wrap(name, getattr(torch.Tensor, name)))
    orig_getitem = torch.Tensor.__getitem__

    def getitem(self, idx):
        keys = idx if isinstance(idx, tuple) else (idx,)
        if active and any(torch.is_tensor(k) and k.dtype == torch.bool for k in keys):
            log.append(("bool-mask indexing", "", 0))
        return orig_getitem(self, idx)

    monkeypatch.setattr(torch.Tensor, "__getitem__", getitem)


def _trainer(tmp_path, *extra):
    from tests.analytic import SceneDataset
    from urdn_cli.cameras import create
    from urdn_cli.train.config import build
    from urdn_cli.train.trainer import Trainer
    from urdn_cli.train.training_data import TrainData

    cam = create("rectilinear", width=64, height=32, fx=36.0, fy=36.0, cx=31.5, cy=15.5, name="rect64")
    cfg = build("tiny", sets=["batch_size=2", "max_steps=3", "epochs=3", "log_every=100", "sample_every=1000",
                              "checkpoint_every=100", "validate=false", "device=cpu", f'luts="{tmp_path / "luts"}"',
                              *extra])
    return Trainer(cfg, tmp_path / "run", TrainData(SceneDataset(cam, n=6, seed=1), cam))


@pytest.mark.slow  # 8 s each measured on the busy 2-core machine
@pytest.mark.parametrize("sets", [(), ("loss.resolution=native", "optim.grad_clip=1.0")])
def test_a_cpu_training_step_reads_nothing_back(tmp_path, monkeypatch, sets):
    """Step 2 of a run (neither a log, sample nor checkpoint step) under a count of host reads."""
    from urdn_cli.train.trainer import Trainer

    log, active, seen = [], [], []
    orig = Trainer._train_step

    def counted(self, loop, batch):
        step = loop.step
        if step == 1:
            active.append(True)
        try:
            return orig(self, loop, batch)
        finally:
            active.clear()
            seen.append(step)

    monkeypatch.setattr(Trainer, "_train_step", counted)
    _count_host_reads(monkeypatch, log, active)
    out = _trainer(tmp_path, *sets).run()
    assert out["steps"] == 3 and seen == [0, 1, 2] and out["skipped_steps"] == 0
    # one read only: on the CPU, apply_step reads ``ok`` (no device to wait for); on CUDA it is the
    # guarded step instead (no read: unit tests above, and the CUDA test below)
    assert [(name, f) for name, f, _ in log] == [("__bool__", "step.py")]
    # the counter does count: the same patch sees the reads of a logging step
    log.clear()
    active.append(True)
    float(torch.ones(()))
    active.clear()
    assert log == [("__float__", "test_no_sync.py", log[0][2])]


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs CUDA (run by benchmarks/gpu_check.py)")
def test_a_cuda_training_step_under_sync_debug_mode_error(tmp_path, monkeypatch):
    from urdn_cli.train.trainer import Trainer

    orig = Trainer._train_step

    def strict(self, loop, batch):
        if loop.step == 1:  # step index 1: neither a log, sample nor checkpoint step
            torch.cuda.synchronize()
            torch.cuda.set_sync_debug_mode("error")
        try:
            return orig(self, loop, batch)
        finally:
            torch.cuda.set_sync_debug_mode(0)

    monkeypatch.setattr(Trainer, "_train_step", strict)
    out = _trainer(tmp_path, "run.device=cuda").run()
    assert out["steps"] == 3 and out["skipped_steps"] == 0


def test_the_fused_projection_gets_the_parameters_on_the_cpu(monkeypatch):
    from urdn_cli.cameras import create
    from urdn_cli.lut import bake
    from urdn_cli.train import view_synthesis as V

    cam = create("kannala_brandt", width=32, height=16, fx=14.0, fy=14.0, cx=15.5, cy=7.5, k1=0.02, k2=-0.01,
                 k3=0.0, k4=0.0, name="kb32")
    lut = bake(cam, (32, 16), scales=1)
    geom = V.WarpGeometry.build(cam, lut.rays(0), lut.valid(0))
    assert geom.params_host.device.type == "cpu"
    torch.testing.assert_close(geom.params_host.float(), geom.params)
    seen = []
    orig = V._ProjectToGrid.apply

    def spy(X, spec, params, size, slack):
        seen.append(params)
        return orig(X, spec, params, size, slack)

    monkeypatch.setattr(V._ProjectToGrid, "apply", spy)
    V.project_to_grid(torch.rand(1, 16, 32, 3) + torch.tensor([0.0, 0.0, 1.0]), geom, 0.0)
    assert len(seen) == 1 and seen[0].device.type == "cpu" and torch.equal(seen[0], geom.params_host.float())
