"""HDF5 schema, load with geometry checks, atomic writes, unreadable files."""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
import textwrap

import h5py
import numpy as np
import pytest

from urdn_cli import __version__, lut
from urdn_cli.cameras import Camera
from urdn_cli.errors import UserError
from urdn_cli.lut import store

from .fixtures import kitti02


@pytest.fixture(scope="module")
def table():
    return lut.bake(kitti02(), (608, 224), scales=4)


@pytest.fixture()
def saved(table, tmp_path):
    return lut.save(table, tmp_path / "luts" / "kitti_02_608x224.h5")


def test_schema_exactly_as_design(table, saved):
    with h5py.File(saved, "r") as f:
        assert f.attrs["format"] == "urdn-lut/1"
        assert f.attrs["model"] == "brown_conrady"
        text = f.attrs["calibration"]
        assert isinstance(text, str)
        assert f.attrs["calibration_sha256"] == hashlib.sha256(text.encode()).hexdigest()
        # the calibration as given, at its own size (before the resize)
        assert Camera.from_yaml(text) == kitti02()
        assert "width: 1392" in text and "height: 512" in text
        assert list(f.attrs["size"]) == [608, 224]
        assert int(f.attrs["num_scales"]) == 4
        assert f.attrs["urdn_version"] == __version__
        assert "crop" not in f.attrs
        assert sorted(f.keys()) == ["scale_0", "scale_1", "scale_2", "scale_3"]
        for s, (w, h) in enumerate([(608, 224), (304, 112), (152, 56), (76, 28)]):
            g = f[f"scale_{s}"]
            assert sorted(g.keys()) == ["rays", "valid"]
            assert g["rays"].dtype == np.float32 and g["rays"].shape == (h, w, 3)
            assert g["valid"].dtype == np.bool_ and g["valid"].shape == (h, w)
            assert list(g.attrs["size"]) == [w, h]
            assert 0 < float(g.attrs["roundtrip_max_px"]) < 1e-4
            np.testing.assert_array_equal(g["rays"][()], table.rays(s))


def test_load_round_trip_and_accessors(table, saved):
    back = lut.load(saved)
    assert back.path == saved
    assert back.camera == table.camera and back.calibration == kitti02()
    assert back.size == (608, 224) and back.num_scales == 4
    for s in range(4):
        np.testing.assert_array_equal(back.rays(s), table.rays(s))
        np.testing.assert_array_equal(back.valid(s), table.valid(s))
    assert back.roundtrip_list == table.roundtrip_list
    assert [i.to_dict() for i in back.table()] == [i.to_dict() for i in table.table()]


def test_load_accepts_training_or_native_camera(table, saved):
    lut.load(saved, expect=table.camera, size=(608, 224))   # the training camera as it is
    lut.load(saved, expect=kitti02(), size=(608, 224))      # the native camera, resized by DESIGN's rule
    lut.load(saved, expect=kitti02().scaled(1216, 448))     # the same lens at any other size


def test_load_refuses_other_size(saved):
    with pytest.raises(lut.LutMismatch, match="baked for 608x224, expected 640x192"):
        lut.load(saved, size=(640, 192))


def test_load_refuses_other_calibration_naming_the_parameter(saved):
    other = kitti02().with_params(fx=959.0)
    with pytest.raises(lut.LutMismatch, match="parameter fx") as e:
        lut.load(saved, expect=other, size=(608, 224))
    assert isinstance(e.value, ValueError)
    assert str(saved) in str(e.value)
    with pytest.raises(lut.LutMismatch, match="model brown_conrady in the table vs rectilinear"):
        lut.load(saved, expect=Camera("rectilinear", dict(fx=400.0, fy=400.0, cx=303.5, cy=111.5), 608, 224))
    # a tiny change below the tolerance of repeated float arithmetic is the same camera
    lut.load(saved, expect=kitti02().with_params(fx=959.791 * (1 + 1e-13)))


def test_load_with_crop(tmp_path):
    crop = (96, 32, 1200, 448)
    path = lut.save(lut.bake(kitti02(), (600, 224), scales=2, crop=crop), tmp_path / "c.h5")
    with h5py.File(path, "r") as f:
        assert list(f.attrs["crop"]) == list(crop)
    back = lut.load(path, expect=kitti02().cropped(*crop).scaled(600, 224))
    assert back.crop == crop
    lut.load(path, expect=kitti02(), crop=crop)
    with pytest.raises(lut.LutMismatch, match="baked with crop 96,32,1200,448"):
        lut.load(path, expect=kitti02())


def test_save_is_atomic_when_writing_fails(table, tmp_path, monkeypatch):
    path = tmp_path / "t.h5"
    real = store._write_scale

    def boom(f, s, lut_):
        if s == 2:
            raise RuntimeError("disk on fire")
        real(f, s, lut_)

    monkeypatch.setattr(store, "_write_scale", boom)
    with pytest.raises(RuntimeError, match="disk on fire"):
        lut.save(table, path)
    assert list(tmp_path.iterdir()) == []  # no final file, no temporary left
    # an existing table survives a failed overwrite untouched
    monkeypatch.setattr(store, "_write_scale", real)
    lut.save(table, path)
    before = path.read_bytes()
    monkeypatch.setattr(store, "_write_scale", boom)
    with pytest.raises(RuntimeError):
        lut.save(table, path)
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["t.h5"]


@pytest.mark.slow  # a killed bake subprocess (~2 s)
def test_bake_killed_midway_leaves_nothing_under_the_final_name(tmp_path):
    """A process SIGKILLed while writing scale 1: the real name never appears."""
    target = tmp_path / "luts" / "kitti_02_152x56.h5"
    code = textwrap.dedent(f"""
        import os, signal
        from urdn_cli import lut
        from urdn_cli.lut import store
        from tests.lut.fixtures import kitti02
        real = store._write_scale
        def die(f, s, t):
            real(f, s, t)
            if s == 1:
                f.flush()
                os.kill(os.getpid(), signal.SIGKILL)
        store._write_scale = die
        lut.save(lut.bake(kitti02(), (152, 56), scales=3), {str(target)!r})
    """)
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    proc = subprocess.run([sys.executable, "-c", code], cwd=root, capture_output=True, timeout=120)
    assert proc.returncode == -9, proc.stderr.decode()[-2000:]
    assert not target.exists()
    leftovers = list(target.parent.iterdir())
    assert len(leftovers) == 1 and leftovers[0].name.startswith(".kitti_02_152x56.h5.")


def test_truncated_foreign_and_missing_files_are_user_errors(saved, tmp_path):
    data = saved.read_bytes()
    trunc = tmp_path / "trunc.h5"
    trunc.write_bytes(data[: len(data) // 2])
    text = tmp_path / "text.h5"
    text.write_text("format: urdn-lut/1\n")
    foreign = tmp_path / "foreign.h5"
    with h5py.File(foreign, "w") as f:
        f.create_dataset("depth", data=np.zeros((4, 4)))
    other = tmp_path / "other.h5"
    with h5py.File(other, "w") as f:
        f.attrs["format"] = "urdn-lut/9"
    missing_group = tmp_path / "missing.h5"
    missing_group.write_bytes(data)
    with h5py.File(missing_group, "a") as f:
        del f["scale_3"]
    cases = {trunc: "cannot read table", text: "cannot read table", foreign: "no 'format' attribute",
             other: "format 'urdn-lut/9'", missing_group: "'scale_3' is missing",
             tmp_path / "nope.h5": "no such table file"}
    for path, msg in cases.items():
        with pytest.raises(UserError, match=msg) as e:
            lut.load(path)
        assert str(path) in str(e.value) and "\n" not in str(e.value)


def test_load_refuses_a_modified_calibration(saved):
    with h5py.File(saved, "a") as f:
        f.attrs["calibration"] = f.attrs["calibration"].replace("959.791", "959.7")
    with pytest.raises(UserError, match="calibration_sha256"):
        lut.load(saved)


def test_default_path_and_get_or_bake(tmp_path):
    cam = kitti02()
    assert str(lut.default_path(cam, (608, 224))) == os.path.join("luts", "kitti_02_608x224.h5")
    odd = Camera.from_dict({**cam.to_dict(), "name": "a b/c"})
    assert lut.default_path(odd, (8, 8)).name == "a_b_c_8x8.h5"
    folder = tmp_path / "luts"
    first = lut.get_or_bake(cam, (152, 56), scales=3, folder=folder)
    # training's own table: content-keyed under auto/, never the user's name
    path = folder / "auto" / f"brown_conrady-152x56-s3-{cam.scaled(152, 56).geometry_sha256()[:12]}.h5"
    assert first.path == path and path.is_file()
    assert not (folder / "kitti_02_152x56.h5").exists()
    stamp = path.stat().st_mtime_ns
    again = lut.get_or_bake(cam.scaled(152, 56), (152, 56), scales=3, folder=folder)  # training camera
    assert again.path == path and path.stat().st_mtime_ns == stamp
    np.testing.assert_array_equal(again.rays(2), first.rays(2))
    # same name, other lens: its own table beside the first, which is untouched
    other = cam.with_params(k1=-0.3)
    fresh = lut.get_or_bake(other, (152, 56), scales=3, folder=folder)
    assert fresh.calibration == other and fresh.path != path and path.stat().st_mtime_ns == stamp
    assert lut.load(fresh.path, expect=other).calibration == other
    # more scales than stored: another table
    assert lut.get_or_bake(other, (152, 56), scales=4, folder=folder).num_scales == 4
    assert not list(folder.rglob(".*"))  # no lock file or temporary left behind


def test_get_or_bake_accepts_a_cropped_table_for_the_training_camera(tmp_path):
    crop = (96, 32, 1200, 448)
    train = kitti02().cropped(*crop).scaled(150, 56)
    path = tmp_path / "kitti_02_150x56.h5"
    lut.save(lut.bake(kitti02(), (150, 56), scales=2, crop=crop), path)
    stamp = path.stat().st_mtime_ns
    got = lut.get_or_bake(train, (150, 56), scales=2, folder=tmp_path)
    assert got.crop == crop and path.stat().st_mtime_ns == stamp
    # the native camera without a crop is another geometry: the user's table is not overwritten;
    # one line names it and the command that rebakes it
    with pytest.raises(UserError, match=r"kitti_02_150x56.h5: this table does not fit .*urdn lut bake .*--force"):
        lut.get_or_bake(kitti02(), (150, 56), scales=2, folder=tmp_path)
    assert path.stat().st_mtime_ns == stamp
    # too few scales in the user's table: refused too, with --scales in the command
    with pytest.raises(UserError, match=r"1 scale\(s\), training needs 3.*--scales 3"):
        lut.save(lut.bake(kitti02(), (152, 56), scales=1), tmp_path / "kitti_02_152x56.h5")
        lut.get_or_bake(kitti02(), (152, 56), scales=3, folder=tmp_path)
