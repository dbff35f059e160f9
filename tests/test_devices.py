"""``--device`` is checked before any file is read: a bad name is one line, exit 2, no traceback."""

from __future__ import annotations

import pytest
import torch
from typer.testing import CliRunner

from urdn_cli.cli.main import app
from urdn_cli.devices import check_device
from urdn_cli.errors import UserError


def test_check_device_names_the_problem():
    assert check_device("cpu") == torch.device("cpu")
    with pytest.raises(UserError, match=r"--device 'banana': not a device \(cpu, cuda, cuda:1, \.\.\.\)"):
        check_device("banana")
    if not torch.cuda.is_available():
        with pytest.raises(UserError, match="--device cuda:1: CUDA is not available on this machine"):
            check_device("cuda:1")


@pytest.mark.parametrize("args", [["predict", "IMG", "--checkpoint", "none.pt"],
                                  ["predict", "IMG", "--checkpoint", "none.pt", "--poses"],
                                  ["eval", "--checkpoint", "none.pt", "--data", "."]])
def test_a_bad_device_is_one_line_before_any_file_is_read(tmp_path, args):
    """The checkpoint does not exist: the device is what is said first, and nothing is written."""
    (tmp_path / "f.png").write_bytes(b"not an image")
    args = [str(tmp_path / "f.png") if a == "IMG" else a for a in args]
    before = sorted(tmp_path.rglob("*"))
    r = CliRunner().invoke(app, [*args, "--device", "banana"])
    assert r.exit_code == 2
    assert r.stderr.strip().splitlines() == ["error: --device 'banana': not a device (cpu, cuda, cuda:1, ...)"]
    assert sorted(tmp_path.rglob("*")) == before
