"""``train/checkpointing.py`` on its own: ``checked_resume`` refuses what cannot be resumed, in one line."""

from __future__ import annotations

import pytest

from tests.evaluate.checkpoint_fixture import make_checkpoint
from tests.train.train_cameras import rect64, tiny_config
from urdn_cli.errors import UserError
from urdn_cli.train.checkpointing import checked_resume, list_or
from urdn_cli.train.run_folder import RunFolder


def test_checked_resume_refuses_a_missing_and_a_light_checkpoint(tmp_path):
    cam, cfg = rect64(), tiny_config(tmp_path / "luts")
    run = RunFolder(tmp_path / "run")
    with pytest.raises(UserError, match="no checkpoint to resume from"):
        checked_resume(run.last, cfg, cam, (64, 32))
    run.checkpoints.mkdir(parents=True)
    make_checkpoint(run.last, cam, size=(64, 32))  # light: weights only, no optimiser state
    with pytest.raises(UserError, match="a light checkpoint") as e:
        checked_resume(run.last, cfg, cam, (64, 32))
    assert "\n" not in str(e.value) and e.value.path == run.last


def test_list_or_compares_tuples_as_lists():
    assert list_or((0, 1)) == [0, 1] and list_or([2]) == [2] and list_or(18) == 18
