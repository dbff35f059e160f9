"""``Trainer(deadline=, clock=)``: the run ends at the deadline whatever its steps cost (an injected clock)."""

from __future__ import annotations

import pytest
import torch

from tests.analytic import SceneDataset
from urdn_cli.cameras import create
from urdn_cli.train.config import build
from urdn_cli.train.trainer import Trainer
from urdn_cli.train.training_data import TrainData


def _setup(tmp_path, max_steps: int):
    cam = create("rectilinear", width=64, height=32, fx=36.0, fy=36.0, cx=31.5, cy=15.5, name="rect64")
    cfg = build("tiny", sets=["batch_size=2", f"max_steps={max_steps}", "epochs=20", "checkpoint_every=100",
                              "log_every=1", "sample_every=1000", "validate=false", f'luts="{tmp_path / "luts"}"'])
    return cfg, TrainData(SceneDataset(cam, n=6, seed=1), cam)


class FakeClock:
    """Time moves only when a step ends, by that step's (made-up) cost in seconds."""

    def __init__(self, costs):
        self.now, self.costs = 100.0, list(costs)

    def __call__(self) -> float:
        return self.now

    def step(self, done: int, total: int) -> None:
        self.now += self.costs[done - 1]


@pytest.mark.slow  # 9 s measured on the busy 2-core machine
def test_training_stops_at_the_first_step_past_the_deadline(tmp_path):
    cfg, data = _setup(tmp_path, max_steps=40)
    clock = FakeClock([1.0, 0.5, 30.0] + [1.0] * 40)  # a slow 3rd step overshoots the 10 s budget
    res = Trainer(cfg, tmp_path / "run", data, on_step=clock.step, deadline=110.0,
                  clock=clock).run()
    assert res["deadline_reached"] and not res["stopped_early"]
    assert res["steps"] == 3 and res["total_steps"] == 40  # the schedule was longer: the deadline ended it
    ck = torch.load(tmp_path / "run" / "checkpoints" / "last.pt", map_location="cpu", weights_only=True)
    assert ck["step"] == 3  # a clean stop: last.pt holds the step the run ended at


@pytest.mark.slow  # 12 s measured on the busy 2-core machine
def test_uneven_fast_steps_run_until_the_deadline_and_a_far_deadline_changes_nothing(tmp_path):
    cfg, data = _setup(tmp_path, max_steps=12)
    clock = FakeClock([0.25, 2.0] * 20)  # 0.25, 2.25 s: step 2's 2 s say step 3 would end past 2.3 s
    res = Trainer(cfg, tmp_path / "a", data, on_step=clock.step, deadline=102.3,
                  clock=clock).run()
    assert res["deadline_reached"] and res["steps"] == 2
    cfg, _ = _setup(tmp_path, max_steps=2)
    clock = FakeClock([0.25, 2.0] * 20)
    res = Trainer(cfg, tmp_path / "b", data, on_step=clock.step, deadline=1e9,
                  clock=clock).run()
    assert not res["deadline_reached"] and res["steps"] == 2


# ---------------------------------------------------------------- the schedule on the time left
def test_one_cycle_at_follows_onecyclelr_phases():
    from urdn_cli.train.optim import one_cycle_at

    top = 2e-3
    assert one_cycle_at(0.0, top) == pytest.approx(top / 25)
    assert one_cycle_at(0.3, top) == pytest.approx(top)
    assert one_cycle_at(1.0, top) == pytest.approx(top / 25 / 1e3)
    assert one_cycle_at(-1.0, top) == one_cycle_at(0.0, top) and one_cycle_at(2.0, top) == one_cycle_at(1.0, top)
    # the cosine halfway through each phase: the mean of its ends
    assert one_cycle_at(0.15, top) == pytest.approx((top / 25 + top) / 2)
    assert one_cycle_at(0.65, top) == pytest.approx((top + top / 25e3) / 2)
    # the same curve as torch's OneCycleLR where its steps land on the phases' ends and middles
    opt = torch.optim.SGD([torch.nn.Parameter(torch.zeros(1))], lr=top)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=top, total_steps=201, pct_start=0.3, final_div_factor=1e3,
                                                anneal_strategy="cos", cycle_momentum=False)
    lrs = [sched.get_last_lr()[0]]
    for _ in range(200):
        opt.step()
        sched.step()
        lrs.append(sched.get_last_lr()[0])
    e1, e2 = 0.3 * 201 - 1, 200  # torch's phase ends (steps)
    for k, lr in enumerate(lrs):  # step k is this far along its phase, so this far along the whole curve
        f = 0.3 * k / e1 if k <= e1 else 0.3 + 0.7 * (k - e1) / (e2 - e1)
        assert lr == pytest.approx(one_cycle_at(f, top), rel=1e-9), k


def _timed(clock, total=1000, deadline=110.0):
    from urdn_cli.train.optim import TimedOneCycle, ranger

    opt = ranger([torch.nn.Parameter(torch.zeros(2))], lr=1e-3)
    return opt, TimedOneCycle(opt, 1e-3, total, deadline, clock)


def test_timed_schedule_is_the_time_fraction_whatever_the_step_times():
    from urdn_cli.train.optim import one_cycle_at

    clock = FakeClock([])
    opt, sched = _timed(clock)
    assert opt.param_groups[0]["lr"] == pytest.approx(1e-3 / 25)  # the warm-up's start, before any step
    for cost in (0.01, 5.0, 0.02, 0.02, 2.0):  # uneven steps: the lr goes by the clock, not the count
        clock.now += cost
        sched.step()
        f = (clock.now - 100.0) / 10.0
        assert sched.fraction == pytest.approx(f) and opt.param_groups[0]["lr"] == pytest.approx(one_cycle_at(f, 1e-3))
    clock.now = 250.0  # past the deadline: fully annealed, and it stays there
    sched.step()
    assert sched.fraction == 1.0 and sched.get_last_lr()[0] == pytest.approx(1e-3 / 25e3)
    # the step cap reached first: annealed at the cap whatever the clock says
    clock = FakeClock([])
    _, capped = _timed(clock, total=4)
    for _ in range(4):
        capped.step()
    assert capped.fraction == 1.0 and capped.get_last_lr()[0] == pytest.approx(1e-3 / 25e3)


def test_timed_schedule_resumes_from_the_share_reached():
    clock = FakeClock([])
    _, a = _timed(clock)
    clock.now = 104.0
    a.step()
    state = a.state_dict()
    assert state["fraction"] == pytest.approx(0.4) and state["total_steps"] == 1000
    clock.now = 200.0  # a later process: 20 s to its own deadline, 60 % of the schedule left
    _, b = _timed(clock, deadline=220.0)
    b.load_state_dict(state)
    assert b.fraction == pytest.approx(0.4) and b.get_last_lr() == a.get_last_lr()
    clock.now = 210.0
    b.step()
    assert b.fraction == pytest.approx(0.4 + 0.6 * 0.5)


@pytest.mark.slow  # 6 steps and 2 epoch checkpoints: ~30 s on the busy 2-core machine
def test_with_a_deadline_the_learning_rate_follows_the_clock_to_the_deadline(tmp_path):
    """Uneven made-up step costs: the run goes on until the deadline (the step cap is far) and the logged
    lr of each step is the one-cycle rate at the share of the time passed. (On this clock time moves after
    the schedule has stepped, so the schedule lags a step behind; a real clock has no lag.)"""
    import json

    from urdn_cli.train.optim import one_cycle_at

    cfg, data = _setup(tmp_path, max_steps=500)  # the cap: 60 steps (20 epochs of 3)
    costs = [0.3, 0.6, 0.2, 0.5] * 20  # after step 6 (2.5 s) its 0.6 s say a 7th would end past 2.5 s
    clock = FakeClock(costs)
    res = Trainer(cfg, tmp_path / "run", data, on_step=clock.step, deadline=102.5, clock=clock).run()
    assert res["deadline_reached"] and res["steps"] == 6 and res["total_steps"] == 60  # 20 epochs of 3
    rows = [json.loads(x) for x in (tmp_path / "run" / "metrics.jsonl").read_text().splitlines()]
    lrs = {r["step"]: r["lr"] for r in rows if "lr" in r}
    top = cfg.optim.lr
    assert lrs[1] == pytest.approx(top / cfg.optim.div_factor)
    for k in range(2, 7):  # step k trains at the rate set after step k-1, when the clock read 100 + costs[:k-2]
        f = max(sum(costs[:k - 2]) / 2.5, (k - 1) / 60)
        assert lrs[k] == pytest.approx(one_cycle_at(f, top, cfg.optim.pct_start, cfg.optim.div_factor,
                                                    cfg.optim.final_div_factor)), k
    assert max(lrs.values()) > 0.8 * top and lrs[4] > lrs[5] > lrs[6]  # up to the peak, then on the way down
    ck = torch.load(tmp_path / "run" / "checkpoints" / "last.pt", map_location="cpu", weights_only=True)
    assert ck["scheduler"]["kind"] == "timed_one_cycle" and ck["scheduler"]["fraction"] == pytest.approx(1.9 / 2.5)
