"""``Trainer(deadline=, clock=)``: the run ends at the deadline whatever its steps cost (an injected clock)."""

from __future__ import annotations

import pytest
import torch

from tests.analytic import SceneDataset
from urdn_cli.cameras import create
from urdn_cli.train.config import build
from urdn_cli.train.trainer import TrainData, Trainer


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
    clock = FakeClock([0.25, 2.0] * 20)  # 0.25, 2.25, 2.5 s: past 2.3 s after step 3
    res = Trainer(cfg, tmp_path / "a", data, on_step=clock.step, deadline=102.3,
                  clock=clock).run()
    assert res["deadline_reached"] and res["steps"] == 3
    cfg, _ = _setup(tmp_path, max_steps=2)
    clock = FakeClock([0.25, 2.0] * 20)
    res = Trainer(cfg, tmp_path / "b", data, on_step=clock.step, deadline=1e9,
                  clock=clock).run()
    assert not res["deadline_reached"] and res["steps"] == 2
