"""The manifest beside a rendered dataset, and the rules ``urdn demo`` sizes and reuses its data by."""

from __future__ import annotations

import pytest

from urdn_cli.budget import Budget, cpu_share, frames_for_budget, is_busy, work_per_sequence
from urdn_cli.data.synthetic import manifest
from urdn_cli.demo import data_options, reusable


def _tree(root):
    (root / "splits").mkdir(parents=True)
    (root / "splits" / "test.txt").write_text("a 1\nb 2\n")
    (root / "img.png").write_bytes(b"x" * 100)
    return root


def test_manifest_lists_the_files_and_finds_what_changed(tmp_path):
    root = _tree(tmp_path / "d")
    manifest.write(root, {"seed": 3})
    m = manifest.read(root)
    assert m["format"] == 1 and m["options"] == {"seed": 3}
    assert m["files"] == {"img.png": 100, "splits/test.txt": 8}
    assert manifest.problem(root, m) is None
    (root / ".urdn_cache").mkdir()
    (root / ".urdn_cache" / "gt.npz").write_bytes(b"cache")  # evaluation's cache: still the same data
    assert manifest.problem(root, m) is None
    (root / "img.png").write_bytes(b"x" * 99)
    assert manifest.problem(root, m) == "img.png has 99 bytes, the manifest says 100"
    (root / "img.png").unlink()
    assert manifest.problem(root, m) == "img.png is missing"


@pytest.mark.parametrize("text", ["", "{", "[]", '{"format": 2, "options": {}, "files": {}}',
                                  '{"format": 1, "options": {}}'])
def test_unreadable_or_foreign_manifests_are_none(tmp_path, text):
    (tmp_path / manifest.NAME).write_text(text)
    assert manifest.read(tmp_path) is None
    assert manifest.read(tmp_path / "missing") is None


def test_reuse_needs_the_same_options_and_frames_in_range():
    want = data_options("kitti", (384, 128), 5, 0)
    found = {**want, "frames": 24}
    assert reusable(found, want, 20, 30) and reusable(found, want, 24, 24)
    assert not reusable(found, want, 25, 30)  # fewer frames than about what fits now: render again
    assert not reusable(found, want, 10, 20)  # more than asked for
    assert not reusable({**found, "seed": 1}, want, 20, 30)
    assert not reusable({**found, "size": [256, 192]}, want, 20, 30)
    assert not reusable(None, want, 20, 30) and not reusable(want, want, 20, 30)  # no frames recorded


def test_frames_are_sized_to_the_budget():
    assert work_per_sequence("kitti", 30) == (62, 32) and work_per_sequence("woodscape", 30) == (31, 30)
    # KITTI layout, 5 sequences, 0.1 s a render, 0.05 s a sweep: 30 frames cost 1.3·5·(6.2 + 1.6) = 50.7 s
    assert frames_for_budget(51.0, 0.1, 0.05, "kitti", 5, 30) == 30
    assert frames_for_budget(50.0, 0.1, 0.05, "kitti", 5, 30) == 29
    n = frames_for_budget(20.0, 0.1, 0.05, "kitti", 5, 30)
    cost = lambda k: 1.3 * 5 * ((2 * k + 2) * 0.1 + (k + 2) * 0.05)  # noqa: E731
    assert cost(n) <= 20.0 < cost(n + 1) and n == 11
    assert frames_for_budget(0.5, 0.1, 0.05, "kitti", 5, 30) == 6  # never fewer than `least`
    assert frames_for_budget(0.5, 0.1, 0.05, "woodscape", 5, 4, least=4) == 4


def test_busy_machine_and_budget_ledger():
    assert cpu_share(0.5, 1.0) == 0.5 and cpu_share(1.8, 1.0, threads=2) == 0.9
    assert is_busy(0.5) and not is_busy(0.95)
    now = [10.0]
    b = Budget.of(60.0, clock=lambda: now[0])
    assert b.deadline == 70.0 and b.left() == 60.0
    with b.phase("synthesis"):
        now[0] += 12.5
    with b.phase("synthesis"):
        now[0] += 0.5
    assert b.spent == {"synthesis": 13.0} and b.left() == 47.0
