"""benchmarks/gpu_check.py, the prepared GPU check, runs end to end on the CPU (``--device cpu --smoke``),
so that a session with a GPU only has to run it."""

from __future__ import annotations

import importlib.util
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "benchmarks" / "gpu_check.py"


def _rows(text: str) -> list[list[str]]:
    """The throughput table's rows (a preset name first)."""
    return [line.split() for line in text.splitlines() if line.split()[:1] in (["tiny"], ["paper"])]


def _check_row(row: list[str], amp: str, cl: str) -> None:
    name, a, c, batch, ours, util, base, util_b, ratio = row
    assert (a, c, batch, util, util_b) == (amp, cl, "1", "-", "-")  # no GPU: no utilisation samples
    assert float(ours) > 0 and float(base) > 0
    assert math.isfinite(float(ratio)) and float(ratio) > 0


def _load():
    spec = importlib.util.spec_from_file_location("gpu_check", SCRIPT)
    gpu_check = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(gpu_check)
    return gpu_check


@pytest.mark.slow  # about 6 s of CPU: four ResNet-18s built, four steps
def test_the_smoke_run_measures_one_configuration(monkeypatch, capsys):
    gpu_check = _load()
    monkeypatch.setattr(sys, "argv", ["gpu_check.py", "--device", "cpu", "--smoke", "--presets", "tiny", "--amp", "off",
                                      "--channels-last", "on", "--skip-loader", "--skip-test"])
    threads = torch.get_num_threads()
    try:
        gpu_check.main()
    finally:
        torch.set_num_threads(threads)
    out = capsys.readouterr().out
    assert out.startswith("device: cpu") and "smoke run: not a measurement" in out
    assert "training throughput at 64x32 on cpu, 2 steps each" in out
    rows = _rows(out)
    assert len(rows) == 1
    _check_row(rows[0], "False", "True")


def test_without_cuda_the_gpu_run_says_so_in_one_line(monkeypatch):
    if torch.cuda.is_available():
        pytest.skip("a CUDA device is present")  # the GPU run then starts for real
    monkeypatch.setattr(sys, "argv", ["gpu_check.py", "--skip-loader", "--skip-test"])
    with pytest.raises(SystemExit) as e:
        _load().main()
    assert e.value.code == "gpu_check: no CUDA device (--device cpu --smoke checks that the script runs)"


@pytest.mark.slow
def test_the_whole_smoke_run_end_to_end():
    r = subprocess.run([sys.executable, str(SCRIPT), "--device", "cpu", "--smoke"], capture_output=True, text=True,
                       cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT)}, timeout=1200)
    assert r.returncode == 0, r.stderr[-3000:]
    out = r.stdout
    assert "SKIPPED [1] tests/train/test_no_sync.py" in out  # part 1: the CUDA test, collected and skipped
    rows = _rows(out)
    assert [(x[0], x[1], x[2]) for x in rows] == [(p, a, c) for p in ("tiny", "paper") for a in ("True", "False")
                                                  for c in ("True", "False")]
    for row in rows:
        _check_row(row, row[1], row[2])
    # part 3: the loader table, urdn and both Monodepth2 baselines at 1 worker
    loaders = [line.split()[0] for line in out.splitlines() if line.split()[1:2] == ["1"]]
    assert loaders == ["urdn", "md2", "md2-1scale"]
