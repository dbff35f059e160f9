"""``urdn demo``: the first command a newcomer runs."""

from __future__ import annotations

import json
import re

import pytest
from typer.testing import CliRunner

from urdn_cli.cli.main import app

runner = CliRunner()


def test_demo_bad_input_exits_2(tmp_path):
    res = runner.invoke(app, ["demo", str(tmp_path / "d"), "--camera", "gopro"])
    assert res.exit_code == 2 and "gopro" in res.stderr and len(res.stderr.strip().splitlines()) == 1
    res = runner.invoke(app, ["demo", str(tmp_path / "d"), "--minutes", "0"])
    assert res.exit_code == 2 and "--minutes" in res.stderr
    (tmp_path / "file").write_text("")
    res = runner.invoke(app, ["demo", str(tmp_path / "file"), "--camera", "kitti"])
    assert res.exit_code == 2 and res.stderr.strip() == f"error: {tmp_path / 'file'}: File exists"


@pytest.mark.slow
def test_demo_one_camera_writes_a_report(tmp_path):
    out = tmp_path / "demo"
    res = runner.invoke(app, ["demo", str(out), "--camera", "kitti", "--minutes", "0.05", "--sequences", "4",
                              "--frames", "6", "--jobs", "1", "--json"])
    assert res.exit_code == 0, res.output + res.stderr
    summary = json.loads(res.stdout)
    assert summary["report"] == str(out / "report.md")
    assert summary["budget_seconds"] == 3.0 and summary["wall_seconds"] > 0
    assert "[kitti] synthesising 4×6 frames" in res.stderr  # log lines are text, not rich markup
    m = summary["cameras"][0]["metrics"]
    assert 0 < m["abs_rel"] < 10 and 0 <= m["a1"] <= 1
    # the seven Eigen metrics are all there and consistent: the δ thresholds nest, the errors are positive
    assert set(m) >= {"abs_rel", "sq_rel", "rmse", "rmse_log", "a1", "a2", "a3"}
    assert m["a1"] <= m["a2"] <= m["a3"] <= 1 and m["sq_rel"] > 0 and m["rmse"] > 0 and m["rmse_log"] > 0
    assert summary["cameras"][0]["steps"] >= 1
    text = (out / "report.md").read_text()
    assert f"{m['abs_rel']:.3f}" in text  # the report prints the numbers the JSON gives
    assert "| KITTI-like raw frames" in text and "abs_rel" in text
    assert "a budget of 0.05 minutes (this run took " in text
    assert "## Time" in text and "Budget 3 s, wall time " in text
    # 6 frames a sequence, unless rendering ran slower than its probe on a busy machine (said on stderr)
    frames = int(re.search(r"^\| kitti \| (\d+) \|", text, re.M).group(1))
    assert frames == 6 or (3 <= frames < 6 and f"slower than the probe: synthesising 4×{frames} frames" in res.stderr)
    assert summary["cameras"][0]["frames"] == 6 and set(summary["cameras"][0]["seconds"]) == {
        "synthesis", "training", "evaluation"}
    # the floor is computed on the same test images and LiDAR points, and the report judges against it
    const = summary["cameras"][0]["best_constant_abs_rel"]
    assert 0 < const < 10
    assert f"against {const:.3f} for the best constant" in text
    for png in ("training_curve.png", "predictions.png", "eval.png"):
        assert (out / "kitti" / png).stat().st_size > 1000
        assert f"kitti/{png}" in text


def test_relay_hands_worker_events_to_log_and_progress():
    import queue

    from urdn_cli.demo import relay

    q: queue.Queue = queue.Queue()
    for item in [("log", "[kitti] training"), ("progress", "kitti: train", 1, 250),
                 ("progress", "kitti: train", 2, 250)]:
        q.put(item)
    logs, bars = [], []
    assert relay(q, logs.append, lambda *a: bars.append(a)) == 3
    assert logs == ["[kitti] training"] and bars == [("kitti: train", 1, 250), ("kitti: train", 2, 250)]
    assert relay(q, logs.append, None) == 0
    q.put(("progress", "x", 1, 2))
    assert relay(q, None, None) == 1  # drained even with nobody drawing


class StepClock:
    """Fake time that moves only with training steps (``seconds_per_step`` each): every phase but training
    is instant, so the deadline logic alone decides how many steps run."""

    def __init__(self, seconds_per_step: float):
        self.now, self.per_step = 1000.0, seconds_per_step

    def __call__(self) -> float:
        return self.now

    def progress(self, events):
        def on(label: str, done: int, total: int) -> None:
            events.append((label, done, total))
            if label.endswith(": train") and done < total:
                self.now += self.per_step
        return on


@pytest.mark.slow
def test_demo_trains_to_the_deadline_and_a_second_run_reuses_its_data(tmp_path):
    from urdn_cli.data.synthetic import manifest
    from urdn_cli.demo import REPORT_RESERVE, disk_use, eval_reserve, run_demo
    from urdn_cli.train.optim import one_cycle_at

    root = tmp_path / "d"
    clock = StepClock(15.0)
    events: list[tuple[str, int, int]] = []
    logs: list[str] = []
    report, (res,) = run_demo(root, 1.0, ["kitti"], sequences=4, frames=6, jobs=1, log=logs.append,
                              progress=clock.progress(events), clock=clock)
    # 60 s budget: the camera's deadline is 57 s, training stops at 57 − eval_reserve(57) = 42.15 s:
    # after the second 15 s step (30 s) a third would end past it
    assert REPORT_RESERVE == 3.0 and abs(eval_reserve(57.0) - 14.85) < 1e-9
    assert res.deadline_reached and res.steps == 2
    train = [(d, t) for label, d, t in events if label == "kitti: train"]
    synth = [(d, t) for label, d, t in events if label == "kitti: synthesise"]
    assert [d for d, _ in train] == [1, 2, 2] and train[-1] == (2, 2)  # the bar ends full
    assert synth and [d for d, _ in synth] == list(range(1, synth[-1][1] + 1))  # every rendered frame
    assert res.spent["training"] == 30.0 and res.spent["synthesis"] == 0.0 and not res.reused
    text = report.read_text()
    assert "Budget 60 s, wall time 30 s (-50 % of the budget)" in text
    assert "| kitti | 6 | 0 | 30 | 0 | 2 | the deadline |" in text
    m = manifest.read(root / "kitti" / "data")
    assert m["options"] == {"preset": "kitti", "size": [384, 128], "sequences": 4, "seed": 0,
                            "lidar_azimuth_step": 0.18, "frames": 6}

    # the same seed and sizes again: the data is reused (checked against the manifest), not rendered
    stamp = (root / "kitti" / "data" / manifest.NAME).stat().st_mtime_ns
    events.clear()
    _, (again,) = run_demo(root, 1.0, ["kitti"], sequences=4, frames=6, jobs=1, log=logs.append,
                           progress=clock.progress(events), clock=clock)
    assert again.reused and again.frames == 6 and again.steps == 2
    assert not [e for e in events if e[0] == "kitti: synthesise"]
    assert any("reusing 4×6 frames" in line for line in logs)
    assert (root / "kitti" / "data" / manifest.NAME).stat().st_mtime_ns == stamp
    assert "| kitti | 6 (reused) |" in (root / "report.md").read_text()

    # 5 s steps: one run to the deadline (42.15 s): 8 steps (40 s; a 9th would end past it); the learning rate
    # followed the clock (up to the peak, then annealed by the deadline), not a step count sized by a probe
    clock = StepClock(5.0)
    events = []
    _, (timed,) = run_demo(root, 1.0, ["kitti"], sequences=4, frames=6, jobs=1, clock=clock,
                           progress=clock.progress(events))
    assert timed.reused and timed.steps == 8 and timed.deadline_reached
    # the demo keeps model.pt (what predict, eval and export take), not the resumable last.pt
    assert timed.checkpoint.name == "model.pt" and timed.checkpoint.is_file()
    assert sorted(p.name for p in timed.checkpoint.parent.iterdir()) == ["model.pt"]
    assert timed.disk["run"] == disk_use(timed.run_dir) and 0 < timed.disk["run"] < 200e6
    assert "## Disk" in (root / "report.md").read_text() and "The demo keeps" in (root / "report.md").read_text()
    lrs = [json.loads(line)["lr"] for line in (timed.run_dir / "metrics.jsonl").read_text().splitlines()
           if '"lr"' in line]
    # each record holds the rate its step trained at: the 8th step's was set after the 7th, when the clock read
    # 30 s (the schedule follows the clock to the 42.15 s deadline, not a step count)
    assert lrs[-1] == pytest.approx(one_cycle_at(30.0 / 42.15, 2e-3, pct_start=0.2), rel=1e-6)
    assert lrs[-1] < 0.3 * 2e-3 and max(lrs) > 0.9 * 2e-3  # SHORT_BUDGET's peak 2e-3 reached, then most of the way down
    train = [(d, t) for label, d, t in events if label == "kitti: train"]
    assert train[-1] == (8, 8) and all(t > d for d, t in train[:-1])  # the bar's total: the steps expected
    assert train[1] == (2, 17)  # after 2 steps in 5 s (the 2nd step's 5 s come after): 2 · 42.15 / 5 ≈ 17


class RenderClock:
    """Fake time that moves only when a frame has rendered (``per_render`` seconds each)."""

    def __init__(self, per_render: float):
        self.now, self.per_render, self.renders = 50.0, per_render, 0

    def __call__(self) -> float:
        return self.now

    def tick(self, done: int, total: int) -> None:
        self.now += self.per_render
        self.renders += 1


def test_pace_guard_raises_only_past_the_limit():
    from urdn_cli.demo import RenderingSlow, RenderProbe, pace_guard

    probe = RenderProbe(per_render=1.0, per_sweep=2.0, share=1.0)
    # timed from the first render's end: the second render (and, for WoodScape, its sweep) is 1.3 · 1 s
    # (1.3 · (1 + 2) s) by the probe, and more than 1.5× that restarts
    for layout, per_render, slow in (("kitti", 1.9, False), ("kitti", 2.0, True),
                                     ("woodscape", 5.8, False), ("woodscape", 5.9, True)):
        clock = RenderClock(per_render)
        on = pace_guard(clock.tick, clock, layout, 8, probe)  # checked after 8 // 4 = 2 renders
        on(1, 10)
        if slow:
            with pytest.raises(RenderingSlow) as e:
                on(2, 10)
            assert e.value.factor == pytest.approx(per_render / (1.3 * (1 + (2 if layout != "kitti" else 0))))
        else:
            on(2, 10)
            on(3, 10)  # checked once only
        assert clock.renders == (2 if slow else 3)


@pytest.mark.slow  # a synthesis (~2 s)
def test_synthesis_that_runs_slow_restarts_with_fewer_frames(tmp_path, monkeypatch):
    """The probe said 1 s per render; the frames take 3 s (2.3× the 1.3 s sized): after 2 renders it
    restarts with the frames the time left fits at that pace, and the dataset on disk has those."""
    import urdn_cli.demo as D
    from urdn_cli.data.synthetic import manifest

    probe = D.RenderProbe(per_render=1.0, per_sweep=1.0, share=1.0, seconds=0.0)
    monkeypatch.setattr(D, "probe_render", lambda *a, **k: probe)
    clock = RenderClock(3.0)
    logs: list[str] = []
    # 80 s fit 8 frames by the probe (1.3 · 2 sequences · (18 renders + 10 sweeps) = 72.8 s); at 2.3× the
    # pace the 74 s left fit fewer than 3, the least it renders
    n, reused, seen = D.demo_data(tmp_path / "d", "kitti", (64, 24), 2, 8, 0, 80.0, log=logs.append,
                                  progress=clock.tick, clock=clock)
    assert (n, reused) == (3, False) and clock.renders == 2 + 2 * (2 * 3 + 2)
    assert any("2.3× slower than the probe: synthesising 2×3 frames instead" in x for x in logs)
    assert seen.share == pytest.approx(1.3 / 3.0)  # marked busy in the report
    assert manifest.read(tmp_path / "d")["options"]["frames"] == 3
    drive = tmp_path / "d" / "2011_09_26" / "2011_09_26_drive_0001_sync" / "image_02" / "data"
    assert len(list(drive.glob("*.png"))) == 3


def test_busy_factor_grows_the_reserve_on_a_busy_machine_only():
    from urdn_cli.budget import BUSY_SHARE, busy_factor

    assert busy_factor(1.0) == 1.0 and busy_factor(BUSY_SHARE) == 1.0  # a free machine: as sized
    assert busy_factor(BUSY_SHARE / 1.2) == pytest.approx(1.2)
    assert busy_factor(0.05) == 1.3 and busy_factor(0.0) == 1.3  # capped
