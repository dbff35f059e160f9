"""Training on a lens zoo (``urdn train --data ZOO``): the zoo index, ``data.lenses``, one dataset of
every chosen lens with its own calibrations, and two steps end to end through the CLI."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import tomllib
from typer.testing import CliRunner

from urdn_cli.cli.main import app
from urdn_cli.data.synthetic.lens_zoo import FAMILIES
from urdn_cli.data.zoo import ZooLens, read_zoo, select_lenses
from urdn_cli.errors import UserError
from urdn_cli.train.camera_sampler import sample_calibrations
from urdn_cli.train.config import build
from urdn_cli.train.training_data import open_training_data

LENSES = [ZooLens(f"lens_{i:02d}_{f}", f, Path(f"/z/{i}")) for i, f in enumerate(FAMILIES * 2)]


def _names(spec: str) -> list[str]:
    return [x.name for x in select_lenses(LENSES, spec)]


def test_data_lenses_chooses_by_lens_or_family_and_a_dash_leaves_out():
    assert len(_names("")) == 12
    assert _names("double_sphere") == ["lens_02_double_sphere", "lens_08_double_sphere"]
    out = _names("-double_sphere")
    assert len(out) == 10 and not any("double_sphere" in n for n in out)
    assert _names("lens_03_kannala_brandt,eucm") == ["lens_03_kannala_brandt", "lens_04_eucm", "lens_10_eucm"]
    assert _names("eucm,-lens_04_eucm") == ["lens_10_eucm"]
    assert len(_names(" -eucm , -rectilinear ")) == 8


@pytest.mark.parametrize("spec, says", [("dubble_sphere", "did you mean 'double_sphere'"),
                                        ("-lens_99_eucm", "did you mean"),
                                        ("eucm,-eucm", "selects no lens")])
def test_a_bad_choice_is_one_line(spec, says):
    with pytest.raises(UserError) as e:
        select_lenses(LENSES, spec)
    assert says in str(e.value) and "\n" not in str(e.value) and str(e.value).startswith("data.lenses: ")


def test_an_index_that_is_not_a_zoo_is_refused(tmp_path):
    (tmp_path / "lenses.json").write_text(json.dumps({"format": "something-else", "version": 1}))
    with pytest.raises(UserError, match="not a lens zoo index"):
        read_zoo(tmp_path)
    (tmp_path / "lenses.json").write_text(json.dumps(
        {"format": "urdn-lens-zoo", "version": 1, "lenses": [{"name": "a", "family": "eucm", "dataset": "../x"}]}))
    with pytest.raises(UserError, match="outside the zoo"):
        read_zoo(tmp_path)


@pytest.fixture(scope="module")
def zoo(tmp_path_factory):
    """Six lenses (every family) at 64x32, one 4-frame sequence each (2 train and 2 val lines)."""
    from urdn_cli.data.synthetic.lens_zoo import synthesize_zoo
    from urdn_cli.data.synthetic.writer import SynthOptions

    out = tmp_path_factory.mktemp("zoo") / "zoo"
    synthesize_zoo(SynthOptions(out=out, size=(64, 32), sequences=1, frames=4, seed=2, lidar_azimuth_step=1.44), 6)
    return out


def _cfg(zoo, *sets):
    return build("tiny", sets=[f'data.root="{zoo}"', "data.size=64x32", *sets])


@pytest.mark.slow  # the zoo's synthesis (~4 s)
def test_the_zoo_opens_as_one_dataset_with_each_lens_its_own_calibration(zoo):
    rows = json.loads((zoo / "lenses.json").read_text())["lenses"]
    td = open_training_data(_cfg(zoo))
    assert len(td.cameras) == 6 and len(td.train) == 12 and len(td.val) == 12 and td.root is None
    assert [c.model for c in td.cameras] == [r["model"] for r in rows]
    assert [c.name for c in td.cameras] == [r["name"] for r in rows]  # renamed after their lens (not all "FV")
    assert td.sampler == "camera" and {(c.width, c.height) for c in td.cameras} == {(64, 32)}
    for i in range(len(td.train)):  # interleaved: item i is lens i % 6, with that lens's calibration and folder
        item = td.train[i]
        assert item["calib"] == i % 6 and Path(item["root"]) == zoo / rows[i % 6]["dataset"]
    assert td.train.sample_calibrations() == [i % 6 for i in range(12)]
    ds_only = open_training_data(_cfg(zoo, 'data.lenses="double_sphere"'))
    assert [c.model for c in ds_only.cameras] == ["double_sphere"] and len(ds_only.train) == 2
    assert ds_only.sampler == "uniform"  # one lens: the permutation, as that lens's own dataset trains
    assert sample_calibrations(ds_only.train.parts[0]) == [0, 0]  # a MonoDataset says too
    rest = open_training_data(_cfg(zoo, 'data.lenses="-double_sphere"'))
    assert len(rest.cameras) == 5 and "double_sphere" not in {c.model for c in rest.cameras}
    assert len(rest.train) == 10 and max(rest.train[i]["calib"] for i in range(10)) == 4


@pytest.mark.slow  # the zoo's synthesis (~4 s)
def test_data_lenses_on_a_dataset_that_is_not_a_zoo_is_refused(zoo):
    with pytest.raises(UserError, match="needs a lens zoo"):
        open_training_data(_cfg(zoo / "lens_00_kannala_brandt", 'data.lenses="eucm"'))


def _train(zoo, run: Path, *sets: str, steps: int = 2, resume: bool = False):
    return CliRunner().invoke(app, ["train", "--preset", "tiny", "--data", str(zoo), "--run-dir", str(run),
                                    "--set", "data.size=64x32", "--set", "optim.batch_size=2",
                                    "--set", f"optim.max_steps={steps}", "--set", "data.workers=0",
                                    "--set", f"data.luts={run.parent / 'luts'}", *sum((["--set", s] for s in sets), []),
                                    *(["--resume"] if resume else []), "--json"])


@pytest.mark.slow  # two steps of two small runs and an evaluation (~40 s on the busy 2-core machine)
@pytest.mark.parametrize("camera_input", ["rays", "none"])
def test_two_steps_on_the_whole_zoo_train_in_distance_and_eval_reads_one_lens(zoo, tmp_path, camera_input):
    run = tmp_path / "run"
    r = _train(zoo, run, f"model.camera_input={camera_input}", "run.validate=true")
    assert r.exit_code == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["steps"] == 2 and out["skipped_steps"] == 0
    assert out["output"] == "distance"  # six families: one quantity, the distance along the ray
    assert out["validation"]["quantity"] == "distance" and out["validation"]["n_images"] == 12
    cfg = tomllib.loads((run / "config.toml").read_text())
    assert cfg["resolved"]["calibrations"] == 6 and cfg["resolved"]["sampler"] == "camera"
    assert len(cfg["resolved"]["tables"]) == 6
    lens = zoo / "lens_03_polynomial"
    tables = sorted(p.name for p in (run.parent / "luts").rglob("*.h5"))
    e = CliRunner().invoke(app, ["eval", "--checkpoint", str(run / "checkpoints" / "model.pt"), "--data", str(lens),
                                 "--luts", str(run.parent / "luts"), "--json"])
    assert e.exit_code == 0, e.stderr
    # the lens trained: eval reads training's table (the same content key), bakes nothing new
    assert sorted(p.name for p in (run.parent / "luts").rglob("*.h5")) == tables
    rep = json.loads(e.stdout)
    assert rep["metrics"]["abs_rel"] > 0 and rep["n_images"] == 2
    if camera_input == "rays":  # the camera-balanced order resumes where it was
        r = _train(zoo, run, f"model.camera_input={camera_input}", "run.validate=true", steps=3, resume=True)
        assert r.exit_code == 0, r.stderr
        assert json.loads(r.stdout)["steps"] == 3


@pytest.mark.slow  # the zoo's synthesis (~4 s)
@pytest.mark.parametrize("spec, says", [("dubble_sphere", "did you mean 'double_sphere'"),
                                        ("-eucm,eucm", "selects no lens")])
def test_a_bad_data_lenses_exits_2_with_one_line_and_writes_nothing(zoo, tmp_path, spec, says):
    run = tmp_path / "run"
    r = _train(zoo, run, f"data.lenses={spec}")
    assert r.exit_code == 2 and says in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert not run.exists()


def test_a_fifo_as_the_zoo_index_is_one_line_never_opened(tmp_path):
    """``lenses.json`` is read bounded, as every input: a FIFO there is refused by name, not read (it
    would block for ever)."""
    import os

    os.mkfifo(tmp_path / "lenses.json")
    with pytest.raises(UserError, match="lenses.json: .*FIFO"):
        read_zoo(tmp_path)
