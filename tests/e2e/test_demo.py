"""``urdn demo``: the first command a newcomer runs."""

from __future__ import annotations

import json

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


def test_demo_one_camera_writes_a_report(tmp_path):
    out = tmp_path / "demo"
    res = runner.invoke(app, ["demo", str(out), "--camera", "kitti", "--minutes", "0.05", "--sequences", "4",
                              "--frames", "6", "--jobs", "1", "--json"])
    assert res.exit_code == 0, res.output + res.stderr
    summary = json.loads(res.stdout)
    assert summary["report"] == str(out / "report.md")
    assert "[kitti] synthesising 4×6 frames" in res.stderr  # log lines are text, not rich markup
    m = summary["cameras"][0]["metrics"]
    assert 0 < m["abs_rel"] < 10 and 0 <= m["a1"] <= 1
    text = (out / "report.md").read_text()
    assert "| KITTI-like raw frames" in text and "abs_rel" in text
    assert "a budget of 0.05 minutes (this run took " in text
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


def test_demo_reports_progress_for_synthesis_and_every_training_step(tmp_path):
    from urdn_cli.demo import run_demo

    events: list[tuple[str, int, int]] = []
    _report, (res,) = run_demo(tmp_path / "d", 0.05, ["kitti"], sequences=4, frames=6, jobs=1,
                               progress=lambda *a: events.append(a))
    train = [(d, t) for label, d, t in events if label == "kitti: train"]
    synth = [(d, t) for label, d, t in events if label == "kitti: synthesise"]
    assert [d for d, _ in train] == list(range(1, res.steps + 1)) and {t for _, t in train} == {res.steps}
    assert synth and [d for d, _ in synth] == list(range(1, synth[-1][1] + 1))  # every rendered frame
